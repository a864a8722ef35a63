"""The three sets of episodes of the deep-RL study, disjoint by construction and checked: the training
episodes, the validation episodes that select a policy, the evaluation seeds that score it.

An episode is a weather seed of the preset's study (its random blocks, its sensor noise) and a window
of its days; two episodes of one seed share their weather, so the sets are kept apart by seed:

- evaluation: the study's seeds 0, 1, ... (``EVALUATION_SEEDS``), the runs the report scores;
- validation: seeds from ``VALIDATION_SEEDS``, chosen by their weather (``validation_episodes``): the
  first seed whose window holds a storm block, the first whose window holds rain and no storm, the first
  of dry weather only, and so on, so that the policy is selected on dry, rain and storm weather alike
  (the preset's official files are the same dry influent for their first 8.4 days: a short window
  after the warm-up is dry whatever the seed);
- training: every other episode, seeds drawn from ``TRAINING_SEEDS`` by each environment's own
  generator (``training_seed``).

``check_disjoint`` refuses sets that share a seed, naming them.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from plant.inputs.weather import weather_blocks

EVALUATION_SEEDS = range(0, 5_000)
"""The seeds the study's evaluation runs may use."""
VALIDATION_SEEDS = range(5_000, 10_000)
"""The seeds validation episodes are chosen from."""
TRAINING_SEEDS = range(10_000, 2**31 - 1)
"""The seeds training episodes are drawn from."""
WEATHER_PATTERNS = ("storm", "rain", "dry")
"""The validation episodes' weather, in turn: a window holding a storm block, one holding rain and no
storm, one of dry weather only (then again)."""


def window_weather(preset_name: str, seed: int, start_d: int, days: int) -> frozenset:
    """The weathers of the blocks the window [start_d, start_d + days) of ``seed``'s scenario covers (the
    warm-up of the preset counts as dry)."""
    from ..setups.presets import preset
    study = preset(preset_name)
    warm = study.warmup_constant_d + study.warmup_dry_d
    blocks = weather_blocks(study.days - warm, study.weather, seed) if study.days > warm else []
    size = study.weather.block_days
    out = set()
    for day in range(start_d, start_d + days):
        out.add("dry" if day < warm else blocks[min((day - warm) // size, len(blocks) - 1)])
    return frozenset(out)


def _fits(weather: frozenset, pattern: str) -> bool:
    if pattern == "storm":
        return "storm" in weather
    if pattern == "rain":
        return "rain" in weather and "storm" not in weather
    return weather == {"dry"}


@lru_cache(maxsize=64)
def validation_episodes(preset_name: str, start_d: int, days: int, n: int) -> tuple:
    """``n`` validation seeds from ``VALIDATION_SEEDS`` whose windows [start_d, start_d + days) cover the
    weathers ``WEATHER_PATTERNS`` in turn (the first seed of each pattern not taken yet)."""
    if n < 1:
        return ()
    chosen = []
    for k in range(n):
        pattern = WEATHER_PATTERNS[k % len(WEATHER_PATTERNS)]
        seed = next((s for s in VALIDATION_SEEDS if s not in chosen
                     and _fits(window_weather(preset_name, s, start_d, days), pattern)), None)
        if seed is None:
            raise ValueError(f"rl_training: no validation seed in {VALIDATION_SEEDS.start}.."
                             f"{VALIDATION_SEEDS.stop - 1} has {pattern} weather in days {start_d}-"
                             f"{start_d + days} of the {preset_name} preset")
        chosen.append(seed)
    return tuple(chosen)


def training_seed(rng: np.random.Generator) -> int:
    """The next training episode's seed, from ``TRAINING_SEEDS``."""
    return int(rng.integers(TRAINING_SEEDS.start, TRAINING_SEEDS.stop))


def check_disjoint(training, validation, evaluation) -> None:
    """Refuse, naming the seeds, sets of episodes that share one: ``training`` (seeds or a range),
    ``validation``, ``evaluation``."""
    sets = {"training": training, "validation": validation, "evaluation": evaluation}
    names = list(sets)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            shared = _shared(sets[a], sets[b])
            if shared:
                raise ValueError(f"rl_training: the {a} and {b} episodes share seed(s) {shared[:5]}: a policy would be "
                                 f"{'selected' if 'validation' in (a, b) else 'scored'} on what it trained on")


def _shared(x, y) -> list:
    if isinstance(x, range) and isinstance(y, range):
        lo, hi = max(x.start, y.start), min(x.stop, y.stop)
        return list(range(lo, min(hi, lo + 5))) if lo < hi else []
    if isinstance(x, range):
        x, y = y, x
    return sorted(s for s in x if s in y)


__all__ = ["EVALUATION_SEEDS", "VALIDATION_SEEDS", "TRAINING_SEEDS", "WEATHER_PATTERNS", "window_weather",
           "validation_episodes", "training_seed", "check_disjoint"]
