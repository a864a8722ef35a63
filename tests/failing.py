"""A controller for the tests of what a failing run does to a study (imported by worker processes and
Dask workers by its path, ``tests.failing:FailsLater``)."""
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP


class FailsLater:
    """A controller that fails after ``after_d`` days [d]."""

    name = "fails later"

    def __init__(self, after_d=0.05):
        self.after_d = after_d

    def reset(self, *, seed=None):
        pass

    def act(self, obs):
        if obs.t_d > self.after_d:
            raise RuntimeError("deliberate failure in a controller")
        return DEFAULT_CLOSED_LOOP, {}
