"""Economic NMPC of the tank-5 DO set-point, built with CasADi from the one plant model.

Every decision (15 min) it minimises the predicted operation cost in EUR over a horizon (default
24 h) with the set-point blocked into moves (default 1 h), solved by IPOPT, warm-started from the
previous solution shifted by one decision.

Prediction model: a reduction of the BSM1 model, derived symbolically from ``model.rhs`` and
``model.streams`` (no second copy of the kinetics):
- the reactor solubles are states, except S_O,5, which the fast DO loop holds at the
  set-point; KLa5 is the value that keeps dS_O,5/dt = 0 (exact, the O2 balance is affine in KLa5),
  bounded to the actuator range;
- particulates of the reactors and the settler TSS are frozen at the measured state (they move
  over days);
- in the settler only S_NO, S_NH and S_ND of the feed layer and the clarification zone above it
  are transported layer by layer (the effluent's N fines see them, and the clarifier delays the
  effluent by hours); everything else passes it as a splitter (tank-5 values);
- Q_a and the other inputs are held at their current values (or, with ``predict_nitrate_loop``,
  Q_a follows the plant's own nitrate PI law with its integral as a state).
Transcription: Radau IIA collocation (stiffly accurate, L-stable; default degree 2, one element
per hour), so the stiff oxygen dynamics of tanks 3-4 are handled implicitly.

Objective: cost [EUR] = integral of (energy + sludge + smoothed fines) + soft constraints on the
effluent (S_NH <= 4, N_tot <= 18 g/m3) with slack weight ``slack_weight`` times the above-limit fine
slope, + a small penalty on set-point moves. State source: the plant (oracle) or an estimator.

The parts, as do-mpc keeps model, optimizer and estimator apart: ``settings`` (``NMPCSettings``),
``forecasts`` (the influent over the horizon), ``prediction`` (the reduced model), ``nlp`` (the
transcription and IPOPT), ``controller`` (``EconomicNMPC``: decisions, warm start, fallback, the
state source).
"""
from .controller import EconomicNMPC
from .forecasts import DiurnalForecast, Forecast, PerfectForecast, make_forecast
from .nlp import TranscribedNLP, transcribe
from .prediction import FROZEN_INDICES, STATE_INDICES, reduced_model
from .settings import ESTIMATED_SIGNALS, FORECAST_MODES, STATE_SOURCES, NMPCSettings

__all__ = ["EconomicNMPC", "NMPCSettings", "Forecast", "PerfectForecast", "DiurnalForecast", "make_forecast",
           "reduced_model", "transcribe", "TranscribedNLP", "FORECAST_MODES", "STATE_SOURCES", "ESTIMATED_SIGNALS",
           "STATE_INDICES", "FROZEN_INDICES"]
