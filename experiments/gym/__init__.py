"""The BSM1 plant as a Gymnasium environment, ``wwtp_bench/BSM1-v0``, and adapters between
Gymnasium policies and our controllers.

    import gymnasium as gym
    env = gym.make("experiments.gym:wwtp_bench/BSM1-v0", preset="daily", days=7)

Registration, and what the installed Gymnasium does with it:
- importing this module registers the id (``register_envs``); Gymnasium 1.x's ``make("module:id")``
  imports the module named before the colon, so the form above needs no import of ours first;
- the package also declares the entry point ``[project.entry-points."gymnasium.envs"]`` naming
  ``register_envs``: Gymnasium 0.26-0.29 loaded that group when imported, so there the plain
  ``make("wwtp_bench/BSM1-v0")`` works after installing; Gymnasium 1.x no longer reads the group,
  so with it the plain id needs ``import experiments.gym`` (or the "module:id" form) first;
- ``register_envs`` is idempotent (importing the module and the entry point both call it); it reads
  Gymnasium's registration module directly, which is complete even while an old Gymnasium is still
  importing itself and loading the plugins.

The environment itself is ``experiments.gym.env.BSM1Env`` (options: see its docstring); it is
imported only when an environment is made, so registering costs nothing.
"""
from __future__ import annotations

from gymnasium.envs.registration import register, registry  # fully loaded even while gymnasium loads plugins

ENV_ID = "wwtp_bench/BSM1-v0"
ENTRY_POINT = "experiments.gym.env:BSM1Env"


def register_envs() -> None:
    """Register ``wwtp_bench/BSM1-v0`` with Gymnasium (once; later calls do nothing)."""
    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point=ENTRY_POINT)


register_envs()

__all__ = ["ENV_ID", "ENTRY_POINT", "register_envs"]
