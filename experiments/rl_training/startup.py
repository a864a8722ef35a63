"""The start-up of a deep agent in the ITPI paper's frame: deep-RL arms of the preset's ITPI study.

An arm ``<algo>_<d>d`` (``sac_0d``, ``dqn_90d``, ...; ``experiments.setups.itpi``) is an agent of
``controllers.deep_rl`` learning online for the whole run from day 0, as the ITPI arms do, the operator
acting for the first d days while the agent learns from its transitions (its replay buffer takes them).
The runs are those of the ITPI study (the same weather, seeds, cost and store), so the operator's and
the ITPI agents' runs of the main job are reused, and the table and figure put the deep agents beside
ITPI: the run's total cost, the saving against the operator and against ITPI without instruction
(mean ± sd over the seeds), and the cumulative saving against the operator over time.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from plant.inputs.influent import STEPS_PER_DAY

from ..setups.itpi import arm_specs, deep_arm_of, instruction_days_of
from ..setups.itpi import label_of as study_label
from ..setups.presets import preset

REFERENCES = ("operator", "itpi_0d", "fixed_1.20")
"""The ITPI study's arms shown beside the deep agents (and the ITPI agent of each deep arm's instruction time)."""


def check_arms(arms: tuple) -> tuple:
    bad = [a for a in arms if deep_arm_of(a) is None]
    if bad:
        raise ValueError(f"--startup: {bad} are not deep-RL arms; expected <dqn|sac|td3>_<days>d, e.g. sac_0d,sac_90d "
                         "(or 'none')")
    return tuple(arms)


def startup_study(preset_name: str, arms: tuple, seeds: int, days: int | None = None, solver=None):
    """The ITPI-family study of the deep arms beside ``REFERENCES``: the preset's run over ``days`` (its
    plant integrated by ``solver`` where given)."""
    base = preset(preset_name, solver)
    itpi = tuple(dict.fromkeys(f"itpi_{deep_arm_of(a)[1]:g}d" for a in arms if deep_arm_of(a)[1] > 0))
    arms = arm_specs(REFERENCES + itpi + tuple(arms), base.agent_settings(), base.operator_settings())
    return dataclasses.replace(base, seeds=seeds, days=days or base.days, arms=arms)


def label_of(arm: str) -> str:
    """The study's label, the ITPI agents named as such beside the deep ones."""
    return f"ITPI, {study_label(arm)}" if instruction_days_of(arm) is not None else study_label(arm)


def export_policies(settings, store, folder) -> list:
    """Write the policy each stored deep-RL run ended with as ``<folder>/<arm>_seed<k>.pt`` with its
    sidecar (``make("sb3", path=...)`` loads it, so the comparison and the scoreboard can score it
    frozen); returns the paths written. A run not stored yet is skipped."""
    from pathlib import Path

    from controllers.deep_rl import DeepRLAgent
    paths = []
    for arm in settings.arm_names:
        if deep_arm_of(arm) is None:
            continue
        for seed in range(settings.seeds):
            rs = settings.run_settings(arm, seed)
            res = store.load(rs)
            state = None if res is None else res.meta.get("controller_state")
            if not state or state.get("policy") is None:  # not stored, or it never trained
                continue
            agent = DeepRLAgent(rs.controller.settings_object())
            agent.set_state(state)
            paths.append(agent.save(Path(folder) / f"{arm}_seed{seed}.pt"))
    return paths


def _mean_sd(x) -> str:
    x = np.asarray(x, float)
    return f"{x.mean():+.2f} ± {x.std(ddof=1):.2f}" if x.size > 1 else f"{x.mean():+.2f}"


def startup_table(study: dict, settings) -> tuple[list[str], list[list[str]], list[dict]]:
    """(columns, rows, records): per arm the run's total cost [kEUR], the saving against the operator
    [%] and against ITPI without instruction [EUR], EQI [kg PU/d], S_NH violation [% of time], the
    mean DO set-point [g/m3], mean ± sd over the seeds, and the compute time of one run [min]."""
    minutes = {arm: float(np.mean(d["compute_s"]) / 60) for arm, d in study.items()}
    total = {a: study[a]["cost_EUR"].sum(axis=-1) for a in study}  # per seed [EUR]
    op, itpi = total["operator"], total.get("itpi_0d")
    rows, records = [], []
    for arm in settings.arm_names:
        t = total[arm]
        sav = 100 * (op - t) / op
        vs_itpi = (itpi - t) if itpi is not None else np.full_like(t, np.nan)
        eqi = np.mean([s["EQI_kgPU_d"] for s in study[arm]["summary"]])
        nh4 = np.mean([s["violations_percent"]["S_NH"] for s in study[arm]["summary"]])
        sp = float(study[arm]["DO_setpoint"].mean())
        records.append({"arm": arm, "label": label_of(arm), "deep": deep_arm_of(arm) is not None,
                        "total_kEUR": float(t.mean() / 1e3), "total_sd_kEUR": float(t.std(ddof=1) / 1e3) if t.size > 1
                        else float("nan"), "saving_vs_operator_percent": float(sav.mean()),
                        "saving_vs_operator_sd_percent": float(sav.std(ddof=1)) if t.size > 1 else float("nan"),
                        "saving_vs_itpi_0d_EUR": float(vs_itpi.mean()),
                        "saving_vs_itpi_0d_sd_EUR": float(vs_itpi.std(ddof=1)) if t.size > 1 else float("nan"),
                        "EQI_kgPU_d": float(eqi), "S_NH_violation_percent": float(nh4), "mean_DO_setpoint_g_m3": sp,
                        "seeds": int(t.size), "compute_per_run_min": minutes[arm]})
        vs = "" if arm == "itpi_0d" else f"{vs_itpi.mean():+.0f}" + (f" ± {vs_itpi.std(ddof=1):.0f}" if t.size > 1
                                                                       else "")
        rows.append([label_of(arm), f"{t.mean() / 1e3:.2f}", _mean_sd(sav), vs, f"{eqi:.0f}", f"{nh4:.1f}",
                     f"{sp:.2f}", f"{minutes[arm]:.1f}"])
    columns = [f"arm ({settings.days} d from day 0)", "cost [kEUR]", "vs operator [%]", "vs ITPI 0 d [EUR]",
               "EQI [kg PU/d]", "S_NH>4 [% time]", "mean DO [g/m3]", "CPU/run [min]"]
    return columns, rows, records


def figure_cumulative(study: dict, settings):
    """The cumulative saving against the operator [kEUR] over the run, mean over the seeds, per arm."""
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9.5, 5.2))
    op = study["operator"]["cost_EUR"]
    days = np.arange(1, op.shape[-1] // STEPS_PER_DAY + 1)
    n = days.size * STEPS_PER_DAY
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, arm in enumerate(a for a in settings.arm_names if a != "operator"):
        diff = (op[:, :n] - study[arm]["cost_EUR"][:, :n]).reshape(op.shape[0], days.size, STEPS_PER_DAY).sum(-1)
        cum = np.cumsum(diff, axis=1).mean(axis=0) / 1e3
        deep = deep_arm_of(arm) is not None
        ax.plot(days, cum, color=colors[i % len(colors)], lw=1.6 if deep else 1.0, ls="-" if deep else "--",
                label=label_of(arm))
    ax.axhline(0, color="black", lw=0.6)
    ax.set_xlabel("day of the run [d]")
    ax.set_ylabel("cumulative saving against the operator [kEUR]")
    ax.set_title(f"Start-up in the ITPI paper's frame ({settings.preset} preset, mean over {op.shape[0]} seeds): "
                 "deep agents (solid) and ITPI and references (dashed)", fontsize=9.5)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    return fig


__all__ = ["REFERENCES", "check_arms", "startup_study", "startup_table", "figure_cumulative", "export_policies"]
