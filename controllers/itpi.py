"""The ITPI agent (Hernandez-del-Olmo et al.): off-policy Q-learning with a polynomial Q.

State s = (NH4, O2), by default both of tank 5 (``ITPISettings.state``, ``STATE_LOCATIONS``),
actions a in {1.20, 1.50, 1.85} g O2/m3 (the DO
set-point handed to the tank-5 PI loop for the next 15 min), per-step cost r in EUR.

    Q(s, a) = sum_{i, j <= 2} alpha_ij[a] (NH4 / nh4_scale)^i (O2 / o2_scale)^j

Q estimates the discounted operation cost, so the greedy action minimises it, and the update
is the off-policy Q-learning target (the paper's eqs 2-3, Algorithm 2):

    delta = r + gamma * min_a' Q(s', a') - Q(s, a),   alpha[a] += step * delta * phi(s) / |phi(s)|^2

During the instruction time the operator (who sees the weather) drives the plant and the agent
learns from its actions; afterwards the agent acts itself and keeps learning. With instruction
time 0 this is the paper's Algorithm 1.

Choices the paper leaves open, made here:
- features are scaled (nh4_scale 10 g N/m3, o2_scale 2 g O2/m3) so that all 9 are of order 1;
- the step is normalised by |phi|^2 (normalised LMS), which keeps the update stable for any
  feature magnitude; default step 0.05;
- exploration: epsilon-greedy with epsilon 0.05 after the instruction (seeded);
- the weights start at zero (no prior), ties are broken towards the lowest set-point;
- divergence guard: any non-finite weight or |weight| above ``max_weight`` raises
  QDivergenceError with the time and the weights, never a silent nonsense policy;
- where the state is read (``state``): ``tank1``..``tank5`` (NH4 and O2 of that tank; the paper's
  text says NH4 and O2, tank 5 is where the DO loop's sensor sits), ``effluent`` (effluent NH4,
  i.e. the settler's top layer, with the O2 of tank 5), or ``authors_wiring`` (what the authors'
  public agent model wires to its "nh" input: the tank-2 nitrate, through their 0.1-20 g N/m3
  limiter, with the O2 of tank 5). The first signal stands in for NH4 in the features;
- the hour of day (``hour_of_day``, beyond the paper, for tariffs whose price changes by the hour):
  n harmonics of the hour multiply the 9 features, so Q stays linear in its weights and the
  normalised step keeps its meaning; None is the paper's state;
- ``reset`` starts an episode and keeps what was learned (the Q weights); a new agent starts from
  zero. ``get_state``/``set_state`` store and restore the weights; ``learning=False`` with
  ``epsilon=0`` and no instruction is the frozen greedy agent.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, Operation
from plant.simulation.contract import Observation

from .operator import Operator, OperatorSettings

ACTIONS_G_M3 = (1.20, 1.50, 1.85)


@dataclass(frozen=True)
class StateLocation:
    """Where the agent's two state signals are read.

    Attributes:
        first: The system state of the first signal, which takes NH4's place in the features [g/m3].
        o2: The system state of the oxygen signal [g O2/m3].
        first_limits_g_m3: (low, high) clip of the first signal [g/m3], or None.
        description: For reports.
    """

    first: str
    o2: str
    first_limits_g_m3: tuple | None
    description: str


STATE_LOCATIONS = {
    **{f"tank{k}": StateLocation(f"tank{k}.S_NH", f"tank{k}.S_O", None, f"NH4 and O2 of tank {k}")
       for k in range(1, 6)},
    "effluent": StateLocation("settler.layer1.S_NH", "tank5.S_O", None, "effluent NH4 and O2 of tank 5"),
    "authors_wiring": StateLocation("tank2.S_NO", "tank5.S_O", (0.1, 20.0),
                                    "nitrate of tank 2 (0.1-20 g N/m3 limiter) and O2 of tank 5, as the "
                                    "authors' public agent model is wired"),
}
"""The places the agent's state can be read, by name."""


class QDivergenceError(RuntimeError):
    """The Q-function weights diverged."""


@dataclass(frozen=True)
class ITPISettings:
    """The ITPI agent.

    Attributes:
        instruction_time_d: Days during which the operator acts [d].
        gamma: Discount [-] (0.92105 = 0.01^(1/56)).
        step: Normalised learning step [-].
        epsilon: Exploration rate after the instruction [-].
        nh4_scale_g_m3: Feature scale of NH4 [g N/m3].
        o2_scale_g_m3: Feature scale of O2 [g O2/m3].
        state: Where the two state signals are read, a name of ``STATE_LOCATIONS`` (default tank5).
        actions_g_m3: The DO set-points [g O2/m3].
        max_weight: Divergence threshold [EUR].
        learning: Whether the agent updates Q (False: a frozen agent).
        operator: The set-points of the instructing operator (``OperatorSettings``).
        hour_of_day: None (the paper's state) or n >= 1: the state also holds the hour of day, as the
            harmonics sin(2 pi k h / 24), cos(2 pi k h / 24), k = 1..n, each multiplied by the 9 polynomial
            features (so that the value of each action can follow a daily price or load profile).
    """

    instruction_time_d: float = 0.0
    gamma: float = 0.92105
    step: float = 0.05
    epsilon: float = 0.05
    nh4_scale_g_m3: float = 10.0
    o2_scale_g_m3: float = 2.0
    state: str = "tank5"
    actions_g_m3: tuple = ACTIONS_G_M3
    max_weight: float = 1e7
    learning: bool = True
    operator: OperatorSettings = OperatorSettings()
    hour_of_day: int | None = field(default=None, metadata={"store_key": "unless_none"})

    def __post_init__(self):
        if isinstance(self.operator, dict):  # from JSON / the registry
            object.__setattr__(self, "operator", OperatorSettings(**self.operator))
        if isinstance(self.actions_g_m3, list):
            object.__setattr__(self, "actions_g_m3", tuple(self.actions_g_m3))
        checks = [
            ("instruction_time_d", self.instruction_time_d >= 0, "a number of days >= 0"),
            ("gamma", 0 <= self.gamma < 1, "in [0, 1)"),
            ("step", 0 < self.step <= 1, "in (0, 1]"),
            ("epsilon", 0 <= self.epsilon <= 1, "in [0, 1]"),
            ("nh4_scale_g_m3", self.nh4_scale_g_m3 > 0, "> 0"),
            ("o2_scale_g_m3", self.o2_scale_g_m3 > 0, "> 0"),
            ("state", self.state in STATE_LOCATIONS, f"one of {list(STATE_LOCATIONS)}"),
            ("actions_g_m3", isinstance(self.actions_g_m3, tuple) and len(self.actions_g_m3) >= 2
             and all(isinstance(a, (int, float)) and not isinstance(a, bool) and 0 < a <= 8 for a in self.actions_g_m3)
             and len(set(self.actions_g_m3)) == len(self.actions_g_m3),
             "a list of at least 2 distinct set-points in (0, 8] g O2/m3"),
            ("learning", isinstance(self.learning, bool), "true or false"),
            ("max_weight", self.max_weight > 0, "> 0"),
            ("hour_of_day", self.hour_of_day is None or (isinstance(self.hour_of_day, int)
                                                         and not isinstance(self.hour_of_day, bool)
                                                         and 1 <= self.hour_of_day <= 6),
             "None (no hour in the state) or a number of harmonics from 1 to 6"),
        ]
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(f"ITPISettings.{name} must be {expected}, got {getattr(self, name)!r}")

    @property
    def location(self) -> StateLocation:
        return STATE_LOCATIONS[self.state]

    @property
    def n_features(self) -> int:
        """Features per action: the 9 polynomial ones, times (1 + 2 n) with n hour-of-day harmonics."""
        return 9 * (1 + 2 * (self.hour_of_day or 0))

    @property
    def signals(self) -> tuple:
        """The system state names of the two signals the agent observes (first, O2) [g/m3]."""
        return (self.location.first, self.location.o2)


def _hour_terms(settings: ITPISettings, t_d) -> np.ndarray:
    """(1, sin 2 pi h/24, cos 2 pi h/24, ...) of the hour of day h at times t_d [d], shape (..., 1 + 2 n)."""
    if t_d is None:
        raise ValueError("ITPISettings.hour_of_day is set: the features need the time t_d [d]")
    phase = 2 * np.pi * (np.asarray(t_d, float) % 1.0)
    terms = [np.ones_like(phase)]
    for k in range(1, settings.hour_of_day + 1):
        terms += [np.sin(k * phase), np.cos(k * phase)]
    return np.stack(terms, axis=-1)


def features(nh4_g_m3: float, o2_g_m3: float, settings: ITPISettings, t_d: float | None = None) -> np.ndarray:
    """The 9 polynomial features NH4^i O2^j (i, j = 0..2) of the scaled state (the same products as
    ``features_many``, on floats: one decision's features without numpy's per-call overhead); with
    ``hour_of_day``, each times the hour-of-day terms at time ``t_d`` [d]."""
    n = float(nh4_g_m3) / settings.nh4_scale_g_m3
    o = float(o2_g_m3) / settings.o2_scale_g_m3
    po = (1.0, o, o * o)
    phi = np.array([a * b for a in (1.0, n, n * n) for b in po])
    if settings.hour_of_day:
        phi = np.outer(_hour_terms(settings, t_d), phi).ravel()
    return phi


def features_many(nh4_g_m3: np.ndarray, o2_g_m3: np.ndarray, settings: ITPISettings,
                  t_d: np.ndarray | float | None = None) -> np.ndarray:
    """``features`` of many states at once: (n,) and (n,) [g/m3] (and times (n,) or one time [d] with
    ``hour_of_day``) -> (n, n_features), feature k = 3 i + j (times the hour term's index x 9)."""
    n = np.asarray(nh4_g_m3, float) / settings.nh4_scale_g_m3
    o = np.asarray(o2_g_m3, float) / settings.o2_scale_g_m3
    pn = np.stack([np.ones_like(n), n, n * n], axis=-1)
    po = np.stack([np.ones_like(o), o, o * o], axis=-1)
    phi = (pn[:, :, None] * po[:, None, :]).reshape(-1, 9)
    if settings.hour_of_day:
        h = np.broadcast_to(_hour_terms(settings, t_d), (phi.shape[0], 1 + 2 * settings.hour_of_day))
        phi = (h[:, :, None] * phi[:, None, :]).reshape(phi.shape[0], -1)
    return phi


class ITPIAgent:
    """The ITPI agent behind the Controller interface."""

    def __init__(self, settings: ITPISettings | None = None, base: Operation = DEFAULT_CLOSED_LOOP,
                 name: str | None = None):
        self.settings = settings or ITPISettings()
        self.operator = Operator(self.settings.operator, base=base)
        self.base = base
        s = self.settings
        self.name = name or (f"ITPI {s.instruction_time_d:g} d" if s.learning else "ITPI (frozen)")
        self._ops = [base.with_do_setpoint(a) for a in s.actions_g_m3]
        self.weights = np.zeros((len(s.actions_g_m3), s.n_features))
        self.n_updates = 0
        self.reset()

    @property
    def learning(self) -> bool:
        return self.settings.learning

    def reset(self, *, seed: int | None = None) -> None:
        """A new episode: the learned Q weights stay, the exploration is reseeded."""
        self.rng = np.random.default_rng(seed)
        self._prev: tuple | None = None  # (features, action index)

    def get_state(self) -> dict:
        """What the agent has learned, as plain data: Q weights [EUR] per action and update count."""
        return {"weights_EUR": self.weights.tolist(), "n_updates": int(self.n_updates),
                "actions_g_m3": list(self.settings.actions_g_m3)}

    def set_state(self, state: dict) -> None:
        w = np.asarray(state["weights_EUR"], float)
        if w.shape != self.weights.shape or not np.all(np.isfinite(w)):
            raise ValueError(f"{self.name}: stored Q weights of shape {w.shape} do not fit this agent's "
                             f"{self.weights.shape} (actions {self.settings.actions_g_m3}) or are not finite")
        if tuple(state.get("actions_g_m3", self.settings.actions_g_m3)) != tuple(self.settings.actions_g_m3):
            raise ValueError(f"{self.name}: stored weights are for actions {state['actions_g_m3']}, this agent "
                             f"has {self.settings.actions_g_m3}")
        self.weights = w.copy()
        self.n_updates = int(state.get("n_updates", 0))

    def frozen(self, name: str | None = None) -> ITPIAgent:
        """A copy that acts greedily on the learned Q and no longer learns or explores."""
        agent = ITPIAgent(dataclasses.replace(self.settings, instruction_time_d=0.0, epsilon=0.0, learning=False),
                          self.base, name or f"{self.name} (frozen)")
        agent.set_state(dict(self.get_state(), n_updates=0))
        return agent

    def q_values(self, phi: np.ndarray) -> np.ndarray:
        return self.weights @ phi

    def greedy(self, phi: np.ndarray) -> int:
        return int(np.argmin(self.q_values(phi)))  # argmin breaks ties towards the first action

    def update(self, phi: np.ndarray, action: int, cost: float, phi_next: np.ndarray,
               t_d: float = float("nan")) -> float:
        """One off-policy Q-learning update; returns the TD error [EUR]."""
        s = self.settings
        target = cost + s.gamma * float(np.min(self.q_values(phi_next)))
        delta = target - float(self.weights[action] @ phi)
        self.weights[action] += s.step * delta * phi / float(phi @ phi)
        self.n_updates += 1
        if not np.abs(self.weights).max() <= s.max_weight:  # also where a weight is NaN or infinite
            raise QDivergenceError(
                f"{self.name}: Q weights diverged at t = {t_d:.4f} d after {self.n_updates} updates "
                f"(max |weight| {np.nanmax(np.abs(self.weights)):.3g} > {s.max_weight:g}); "
                f"last TD error {delta:.3g} EUR, weights per action: {self.weights.round(3).tolist()}")
        return delta

    def _action_index_of(self, setpoint: float) -> int:
        acts = np.asarray(self.settings.actions_g_m3)
        i = int(np.argmin(np.abs(acts - setpoint)))
        if abs(acts[i] - setpoint) > 1e-9:
            raise ValueError(f"{self.name}: the operator's set-point {setpoint} g O2/m3 is not one "
                             f"of the agent's actions {tuple(acts)}")
        return i

    def observe(self, obs: Observation) -> tuple[float, float]:
        """The agent's two state signals [g/m3] (the first clipped to its limiter, where it has one)."""
        loc = self.settings.location
        first = obs.measured(loc.first)
        if loc.first_limits_g_m3 is not None:
            first = min(max(first, loc.first_limits_g_m3[0]), loc.first_limits_g_m3[1])
        return first, obs.measured(loc.o2)

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        s = self.settings
        phi = features(*self.observe(obs), s, obs.t_d)
        info: dict = {}
        if self._prev is not None and self.learning:
            if obs.last_step is None or "cost_EUR" not in obs.last_step:
                raise ValueError(f"{self.name}: the observation has no last_step['cost_EUR']; run "
                                 "simulate(..., step_summary=plant.economics.cost.StepCost())")
            info["td_error_EUR"] = self.update(*self._prev[:2], obs.last_step["cost_EUR"], phi, obs.t_d)
        instructed = obs.t_d < s.instruction_time_d
        if instructed:
            a = self._action_index_of(self.operator.setpoint_for(obs.weather))
        elif s.epsilon > 0 and self.rng.random() < s.epsilon:
            a = int(self.rng.integers(len(s.actions_g_m3)))
        else:
            a = self.greedy(phi)
        self._prev = (phi, a)
        info.update(action_index=a, DO_setpoint_g_m3=s.actions_g_m3[a], instructed=instructed)
        return self._ops[a], info


__all__ = ["ITPIAgent", "ITPISettings", "QDivergenceError", "features", "features_many", "ACTIONS_G_M3",
           "STATE_LOCATIONS",
           "StateLocation"]
