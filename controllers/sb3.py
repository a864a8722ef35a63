"""The Stable-Baselines3 plumbing the deep-RL controllers share (the optional extra ``rl``): its modules
imported on demand, an environment that carries only an interface's spaces, a silent logger."""
from __future__ import annotations

import numpy as np

from .rl_interface import Interface

OFF_POLICY = ("dqn", "sac", "td3")
"""The off-policy algorithms (a replay buffer; the online agents of ``controllers.deep_rl``)."""


def sb3_modules():
    """The stable_baselines3 and torch modules, or an ImportError that says how to install them."""
    try:
        import stable_baselines3
        import torch
    except ImportError as exc:
        raise ImportError(f"the deep-RL controllers need the optional extra 'rl' ({exc.name} is missing): "
                          "python -m pip install -e '.[rl]'") from None
    return stable_baselines3, torch


def spaces_env(interface: Interface):
    """A Gymnasium env that only carries the spaces (Stable-Baselines3 builds its networks from an env;
    the plant is stepped by the study's loop, never by this)."""
    import gymnasium

    class _Spaces(gymnasium.Env):
        observation_space, action_space = interface.observation_space, interface.action_space

        def reset(self, *, seed=None, options=None):
            return np.zeros(self.observation_space.shape), {}

        def step(self, action):
            raise RuntimeError("the deep-RL agent's spaces env is not stepped: the study's loop drives the plant")

    return _Spaces()


def quiet_logger():
    """A Stable-Baselines3 logger that writes nothing (a training here records its own learning curve)."""
    from stable_baselines3.common.logger import Logger
    return Logger(folder=None, output_formats=[])


__all__ = ["OFF_POLICY", "sb3_modules", "spaces_env", "quiet_logger"]
