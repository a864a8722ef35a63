"""An example controller for the scoreboard (README: "Add your controller to the scoreboard"):

    python -m experiments.bsm1_scoreboard --rows default \\
        --controller experiments.bsm1_scoreboard.example:AmmoniumStepDO --set high_g_m3=2.5
"""
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP


class AmmoniumStepDO:
    """Tank-5 DO set-point [g O2/m3]: ``high_g_m3`` while the tank-5 NH4 sensor reads above
    ``nh4_g_m3`` [g N/m3], else ``low_g_m3``; the nitrate loop stays at its BSM1 default."""

    def __init__(self, low_g_m3: float = 1.5, high_g_m3: float = 2.5, nh4_g_m3: float = 3.0):
        self.low_g_m3, self.high_g_m3, self.nh4_g_m3 = low_g_m3, high_g_m3, nh4_g_m3
        self.name = f"NH4 step DO {low_g_m3:g}/{high_g_m3:g}"

    def reset(self, *, seed=None):
        pass

    def act(self, obs):
        nh4 = obs.measured("tank5.S_NH")
        do = self.high_g_m3 if nh4 > self.nh4_g_m3 else self.low_g_m3
        return DEFAULT_CLOSED_LOOP.with_do_setpoint(do), {"nh4_g_m3": nh4}
