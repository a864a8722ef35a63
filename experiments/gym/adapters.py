"""Adapters both ways between Gymnasium policies and our controllers.

- ``PolicyController``: a Gymnasium policy (a function of the observation vector returning an
  action) as a ``plant.simulation.contract.Controller``, so it runs in ``simulate`` and in every study; given
  by import path it is plain data, so it can be a study arm:
  ``spec("experiments.gym.adapters:PolicyController", policy="mypkg.mod:policy")``;
- ``ControllerPolicy``: one of our controllers acting in a ``BSM1Env``: it sees the plant's full
  ``Observation`` (every state, the weather, the last interval's cost: what ``simulate`` hands it)
  and its ``Operation`` becomes the environment's action;
- ``run_episode``: one episode of a policy in an environment.

Choices made here:
- the observation and action vectors are built by the environment's own ``Interface``, so a
  policy sees the same numbers in a study as in the environment made with the same options;
- an operation the action space cannot express (another loop changed, a set-point not among the
  discrete ones, outside the box) is an error naming it, never rounded to a near action;
- a policy or controller with ``reset(seed=)`` is reset with the episode's seed; a study's run seeds
  it with the run's seed, as ``simulate`` does with any controller.
"""
from __future__ import annotations

import importlib

import numpy as np

from controllers.rl_interface import Interface
from plant.instrumentation.operation import Operation
from plant.simulation.contract import Observation


def _policy_of(policy):
    if callable(policy):
        return policy
    if isinstance(policy, str) and ":" in policy:
        module, _, attr = policy.partition(":")
        try:
            obj = importlib.import_module(module)
            for part in attr.split("."):
                obj = getattr(obj, part)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"PolicyController: policy {policy!r} cannot be imported ({exc})") from None
        if callable(obj):
            return obj
    raise ValueError(f"PolicyController: policy must be a callable (observation -> action) or an import path "
                     f"'package.module:function', got {policy!r}")


class PolicyController:
    """A Gymnasium policy as a Controller.

    policy: callable (observation vector -> action) or import path 'package.module:function';
    signals, observe_weather, action_space, setpoints_g_m3, setpoint_bounds_g_m3, handles,
    observe_time_of_day: the options of the ``BSM1Env`` the policy was made for (same defaults); name:
    shown in reports. It declares the handles its actions set (``plant.instrumentation.handles``); a plant it runs on
    needs the DO loops of their tanks (``Instrumentation.with_do_loops``), as the environment has them.
    """

    def __init__(self, policy, signals=None, observe_weather=False, action_space="discrete", setpoints_g_m3=None,
                 setpoint_bounds_g_m3=None, name: str | None = None, handles=None, observe_time_of_day=False):
        self.policy = _policy_of(policy)
        self.interface = Interface(signals=signals, observe_weather=observe_weather, action_space=action_space,
                                   setpoints_g_m3=setpoints_g_m3, setpoint_bounds_g_m3=setpoint_bounds_g_m3,
                                   handles=handles, observe_time_of_day=observe_time_of_day, owner="PolicyController")
        self.handles = self.interface.handles
        self.name = name or f"policy {getattr(self.policy, '__name__', type(self.policy).__name__)}"

    def reset(self, *, seed: int | None = None) -> None:
        if callable(getattr(self.policy, "reset", None)):
            self.policy.reset(seed=seed)

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        return self.interface.decide(self.policy(self.interface.observe(obs)))


class ControllerPolicy:
    """One of our controllers acting in a ``BSM1Env``: ``policy(observation) -> action``.

    ``reset(seed=)`` starts the controller's episode (``run_episode`` calls it with the episode's
    seed); each call reads the plant's ``Observation`` from the environment, asks the controller and
    returns the action for its ``Operation`` (ValueError where the action space cannot express it).
    """

    def __init__(self, controller, env):
        self.controller, self.env = controller, env.unwrapped
        self.name = getattr(controller, "name", type(controller).__name__)
        self.last_info: dict = {}

    def reset(self, *, seed: int | None = None) -> None:
        self.controller.reset(seed=seed)

    def __call__(self, observation=None):
        operation, self.last_info = self.controller.act(self.env.plant_observation())
        return self.env.interface.action_of(operation, who=f"controller {self.name!r}")


def run_episode(env, policy, *, seed: int | None = None) -> dict:
    """One episode of ``policy`` (observation -> action) in ``env``: resets both with ``seed`` (the
    policy if it has ``reset(seed=)``; with seed None, the policy gets the episode's drawn seed) and
    steps to the end. Returns {'rewards': array [-EUR], 'infos': [info per step], 'seed': int}."""
    obs, info = env.reset(seed=seed)
    if callable(getattr(policy, "reset", None)):
        policy.reset(seed=info["seed"])
    rewards, infos = [], []
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        rewards.append(reward)
        infos.append(info)
        done = terminated or truncated
    return {"rewards": np.array(rewards), "infos": infos, "seed": int(env.unwrapped.episode_seed)}


__all__ = ["PolicyController", "ControllerPolicy", "run_episode"]
