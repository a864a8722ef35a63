"""A mutation check of the modules whose numbers users rely on: named, deliberate breaks of the code,
each of which the test suite must detect.

    python tests/mutation_check.py [--only NAME ...] [--list]

Each mutation replaces one exact snippet in one file of a scratch copy of the repository and runs the
tests that cover that module there (``python -m pytest -x -q -p no:cacheprovider <tests>``). A mutation
is *killed* when the tests fail, *survives* when they pass. The repository itself is never touched.
A mutation whose snippet is not found is reported as stale (the code moved on; update the list).
It is not part of the default test run (it runs the suite once per mutation: about 20-40 min).
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str
    old: str
    new: str
    tests: tuple


MUTATIONS = (
    # the four that once left the whole suite green
    Mutation("BSM1 DO-loop gain 25 -> 10", "plant/instrumentation/loops.py",
             "PIParameters(K=25.0, Ti_d=0.002", "PIParameters(K=10.0, Ti_d=0.002",
             ("tests/test_reference.py", "tests/test_parameters_and_evaluation.py")),
    Mutation("step charged its start cost only", "plant/economics/cost.py",
             "r = 0.5 * (rates(x0, op, d0) + rates(x1, op, d1)) * dt",
             "r = rates(x0, op, d0) * dt",
             ("tests/test_weather_cost_operator.py",)),
    Mutation("PI transfer function: integral action doubled", "controllers/tuning.py",
             "control.tf([p.K * p.Ti_d, p.K], [p.Ti_d, 0.0])", "control.tf([p.K * p.Ti_d, 2 * p.K], [p.Ti_d, 0.0])",
             ("tests/test_do_loop.py",)),
    Mutation("diurnal forecast shifted by 12 h", "controllers/nmpc/forecasts.py",
             "phase = np.mod(np.asarray(times_d, float), 1.0)", "phase = np.mod(np.asarray(times_d, float) + 0.5, 1.0)",
             ("tests/test_nmpc.py",)),
    # others the issue named
    Mutation("ITPI reads features(0, 0) instead of its state", "controllers/itpi.py",
             "phi = features(*self.observe(obs), s, obs.t_d)", "phi = features(0.0, 0.0, s, obs.t_d)",
             ("tests/test_itpi.py",)),
    Mutation("ITPI ignores the authors' limiter", "controllers/itpi.py",
             "first = min(max(first, loc.first_limits_g_m3[0]), loc.first_limits_g_m3[1])", "pass",
             ("tests/test_itpi.py",)),
    Mutation("ITPI exploration removed", "controllers/itpi.py",
             "elif s.epsilon > 0 and self.rng.random() < s.epsilon:", "elif False:", ("tests/test_itpi.py",)),
    Mutation("weather probabilities hard-coded", "plant/inputs/weather.py",
             "p=settings.probabilities", "p=(0.7, 0.2, 0.1)", ("tests/test_weather_cost_operator.py",)),
    Mutation("the dry file for every 14-day block", "plant/inputs/weather.py",
             "parts = [files[w] for w in blocks]", 'parts = [files["dry"] for w in blocks]',
             ("tests/test_weather_cost_operator.py",)),
    Mutation("energy and sludge columns swapped in the study's PDF table", "experiments/instruction_time/report.py",
             '_fmt(r["energy_kEUR"]), _fmt(r["sludge_kEUR"])', '_fmt(r["sludge_kEUR"]), _fmt(r["energy_kEUR"])',
             ("tests/test_instruction_time.py",)),
    # the cost, the evaluation, the PI law, the ITPI update, the store, the operator
    Mutation("fine: no jump at the limit", "plant/economics/cost.py",
             "fine.da * fine.limit + fine.b0 + fine.db * (C - fine.limit))",
             "fine.da * fine.limit + fine.db * (C - fine.limit))", ("tests/test_weather_cost_operator.py",)),
    Mutation("authors' form: fines not divided by 10", "plant/economics/cost.py",
             'return 10.0 if self.form == "authors_fines_div10" else 1.0', "return 1.0",
             ("tests/test_weather_cost_operator.py",)),
    Mutation("authors' sludge without the / 1000", "plant/economics/cost.py",
             "sludge_kg_d = (tss_w + tss_e) / 1000.0", "sludge_kg_d = tss_w + tss_e",
             ("tests/test_weather_cost_operator.py",)),
    Mutation("the paper preset's warm-up skipped", "plant/inputs/weather.py",
             "    warm = warmup_constant_d + warmup_dry_d\n", "    warm = 0\n",
             ("tests/test_instruction_time.py",)),
    Mutation("energy share read from the sludge", "experiments/setups/itpi.py",
             'for k in ("energy", "sludge", "fines")))', 'for k in ("sludge", "energy", "fines")))',
             ("tests/test_instruction_time.py",)),
    Mutation("consistent sludge from concentrations", "plant/economics/cost.py",
             "sludge_kg_d = (tss_w * Q_w + tss_e * Q_e) / 1000.0", "sludge_kg_d = tss_w + tss_e",
             ("tests/test_weather_cost_operator.py",)),
    Mutation("aeration energy with the wrong saturation factor", "plant/bsm1/evaluation.py",
             "aeration = plant.S_O_sat / 1800.0 *", "aeration = plant.S_O_sat / 1000.0 *",
             ("tests/test_reference.py",)),
    Mutation("EQI without nitrate", "plant/bsm1/evaluation.py",
             'load = sum(w[k] * qv[k] for k in ("TSS", "COD", "TKN", "S_NO", "BOD5"))',
             'load = sum(w[k] * qv[k] for k in ("TSS", "COD", "TKN", "BOD5"))', ("tests/test_reference.py",)),
    Mutation("PI law without anti-windup", "plant/instrumentation/loops.py",
             "d_integral = p.K / p.Ti_d * e + (u - u_raw) / p.Tt_d", "d_integral = p.K / p.Ti_d * e",
             ("tests/test_parameters_and_evaluation.py", "tests/test_do_loop.py")),
    Mutation("ITPI target with max instead of min", "controllers/itpi.py",
             "target = cost + s.gamma * float(np.min(self.q_values(phi_next)))",
             "target = cost + s.gamma * float(np.max(self.q_values(phi_next)))", ("tests/test_itpi.py",)),
    Mutation("ITPI reset forgets what it learned", "controllers/itpi.py",
             "        self.rng = np.random.default_rng(seed)\n",
             "        self.rng = np.random.default_rng(seed)\n        self.weights = 0 * self.weights\n",
             ("tests/test_controller_contract.py", "tests/test_itpi.py")),
    Mutation("operator: rain and storm set-points swapped", "controllers/operator.py",
             'return float(getattr(self, f"{weather}_g_m3"))',
             'return float(getattr(self, f"{ {"rain": "storm", "storm": "rain"}.get(weather, weather)}_g_m3"))',
             ("tests/test_weather_cost_operator.py",)),
    Mutation("store key ignores the settings", "experiments/core/store.py",
             '"settings": to_jsonable(settings)}', '"settings": type(settings).__name__}', ("tests/test_store.py",)),
    Mutation("store trusts a file of other settings", "experiments/core/store.py",
             'if res.meta.get("settings") != want or res.meta.get("key") != settings_key(settings):', "if False:",
             ("tests/test_store.py",)),
    Mutation("NMPC without soft-constraint price", "controllers/nmpc/nlp.py",
             "h * b[i - 1] * s.slack_weight *", "h * b[i - 1] * 0.0 *", ("tests/test_nmpc.py",)),
    # sensors and the estimator
    Mutation("EKF re-initialisation keeps the old covariance", "controllers/estimator.py",
             "                P = self._initial_P(x)\n", "                pass\n", ("tests/test_estimator.py",)),
    Mutation("estimation error against the truth one step late", "experiments/controller_comparison/analysis.py",
             "        err = est[ok] - true[ok]\n", "        err = est[ok] - np.roll(true, 1)[ok]\n",
             ("tests/test_comparison_and_sweep.py",)),
    Mutation("class-B0 sensors read the class-A column of the official noise file", "plant/instrumentation/noise.py",
             'OFFICIAL_NOISE_COLUMN = {"A": 2, "B0": 3, "C0": 4}', 'OFFICIAL_NOISE_COLUMN = {"A": 2, "B0": 2, "C0": 4}',
             ("tests/test_official_noise.py", "tests/test_reference.py")),
    Mutation("the official noise read at the absolute time, not from the run's start",
             "plant/instrumentation/noise.py",
             "pos = (t - self.t0_d) * self._per_day", "pos = t * self._per_day", ("tests/test_official_noise.py",)),
    Mutation("the authors' NH4 sensor as class A", "experiments/setups/presets.py",
             'Sensor("tank5.S_NH", "B0", 0.0, 20.0),           # the agent', 'Sensor("tank5.S_NH", "A", 0.0, 20.0),  #',
             ("tests/test_instruction_time.py",)),
    # the speed-ups of issue 13: same numbers, and one BLAS thread in every run
    Mutation("the buffered sensor read hands out its buffer", "plant/bsm1/simulator.py",
             "        evaluate()\n        return y_out.copy()", "        evaluate()\n        return y_out",
             ("tests/test_sensors.py",)),
    Mutation("a run keeps the BLAS threads it finds", "experiments/core/runs.py",
             "    one_blas_thread()\n    started, cpu_started", "    started, cpu_started",
             ("tests/test_parallel.py",)),
    # a controller cannot change the plant, and what it returns is checked (issue 23)
    Mutation("the observation hands out the run's influent", "plant/simulation/contract.py",
             '        object.__setattr__(self, "influent", read_only_copy(self.influent, "influent"))\n', "",
             ("tests/test_isolation.py",)),
    Mutation("an operation outside the actuator limits passes", "plant/simulation/contract.py",
             "    bad = limits.violations(operation) if limits is not None and operation is not checked else []",
             "    bad = []",
             ("tests/test_isolation.py",)),
    Mutation("a failing run stops the others", "experiments/core/parallel.py",
             "                if isinstance(exc, RunFailed):  # that run's failure only: the others go on",
             "                if False:", ("tests/test_parallel.py",)),
    # the ammonium cascade (ABAC, issue 25)
    Mutation("the ammonium cascade reads the true NH4", "plant/bsm1/system.py",
             'nh = loop_reading("tank5.S_NH", x[reactor_index(5, "S_NH")])', 'nh = x[reactor_index(5, "S_NH")]',
             ("tests/test_abac.py",)),
    Mutation("the ammonium cascade direct acting", "plant/bsm1/system.py",
             'sp_nh, di = pi_law(nh, op[OP["NH5_setpoint_g_m3"]],',
             'sp_nh, di = pi_law(op[OP["NH5_setpoint_g_m3"]], nh,', ("tests/test_abac.py",)),
    Mutation("the load feedforward with its sign flipped", "plant/instrumentation/loops.py",
             "return self.ff_gain_g_m3 * (q_in_m3_d", "return -self.ff_gain_g_m3 * (q_in_m3_d",
             ("tests/test_abac.py",)),
    Mutation("the cascade's integral off the back-calculation", "plant/bsm1/system.py",
             "    return sp_nh, on_nh, di\n",
             '    return sp_nh, on_nh, cascade.pi.K / cascade.pi.Ti_d * (nh - op[OP["NH5_setpoint_g_m3"]])\n',
             ("tests/test_abac.py",)),
    Mutation("a replayed step takes the tape's state before it", "plant/simulation/loop.py",
             "X[k + 1] = tape.states[k + 1]", "X[k + 1] = tape.states[k]",
             ("tests/test_simulate.py",)),
    Mutation("a replay goes on after the operations differ", "plant/simulation/loop.py",
             "tape = self._tape = None  # the run does something else", "pass  # the run does something else",
             ("tests/test_simulate.py",)),
    Mutation("the estimator starts nominal whatever the context says", "controllers/registry.py",
             "start = context.estimator_start\n", "start = None\n",
             ("tests/test_comparison_and_sweep.py",)),
    Mutation("the tariff verdict says lower for a higher price", "experiments/controller_comparison/tariffs.py",
             'cheaper = r["mean_price_paid_EUR_kWh"] < rule', 'cheaper = r["mean_price_paid_EUR_kWh"] > rule',
             ("tests/test_comparison_and_sweep.py",)),
    # what is loaded runs nothing, every input that shapes a number is checked (issue 34)
    Mutation("a policy's weights unpickled without torch's restriction", "controllers/policy_files.py",
             "weights_only=True, map_location", "weights_only=False, map_location", ("tests/test_trust.py",)),
    Mutation("a policy file no longer compared with its sidecar's hash", "controllers/policy_files.py",
             'if doc["sha256"] != digest:', "if False:", ("tests/test_trust.py",)),
    Mutation("an edited stored run trusted", "experiments/core/store.py",
             "        why = unverified(res)\n", "        why = None\n", ("tests/test_trust.py",)),
    Mutation("a step cost not the sum of its terms trusted", "experiments/core/store.py",
             "        if gap.any():", "        if False:", ("tests/test_trust.py",)),
    Mutation("a price file's unit not checked", "plant/economics/tariff.py",
             "if why is not None and self.check_unit:", "if False:", ("tests/test_trust.py",)),
    Mutation("a price file's bytes not hashed where they are read again", "plant/economics/tariff.py",
             "if sha256 is not None and digest != sha256:", "if False:", ("tests/test_trust.py",)),
    Mutation("an unverified checkpoint unpickled", "experiments/rl_training/train.py",
             "        bad = signing.problems(ck, required=CHECKPOINT_FILES)", "        bad = []",
             ("tests/test_rl_training.py",)),
    Mutation("the training reward not divided by its scale", "experiments/rl_training/train.py",
             "reward = (reward + self.reward_offset) / self.reward_scale", "reward = reward + self.reward_offset",
             ("tests/test_trust.py",)),
    Mutation("the reward not centred by its offset", "experiments/rl_training/train.py",
             "reward = (reward + self.reward_offset) / self.reward_scale", "reward = reward / self.reward_scale",
             ("tests/test_trust.py",)),
    Mutation("a training keeps its last policy, not the validation's best", "experiments/rl_training/train.py",
             "shutil.copyfile(folder / BEST, folder / POLICY)", "shutil.copyfile(folder / LAST, folder / POLICY)",
             ("tests/test_rl_study.py",)),
    Mutation("a blind interface sees the plant", "controllers/rl_interface.py",
             "        if self.blind:\n            return np.ones(1)",
             "        if False:\n            return np.ones(1)",
             ("tests/test_rl_study.py",)),
    Mutation("the IQM is the mean", "experiments/rl_training/analysis.py",
             "return float(trim_mean(np.asarray(x, float), 0.25))", "return float(np.mean(x))",
             ("tests/test_rl_study.py",)),
    Mutation("a replay takes a near-equal operation for the taped one", "plant/simulation/loop.py",
             "np.array_equal(op_vec, tape.operations[k])", "np.allclose(op_vec, tape.operations[k], atol=1e-2)",
             ("tests/test_trust.py",)),
    Mutation("the scoreboard evaluates the whole weather run", "experiments/bsm1_scoreboard/settings.py",
             "evaluate_from_d=float(self.days) / 2", "evaluate_from_d=None", ("tests/test_trust.py",)),
    Mutation("the scoreboard takes one controller twice", "experiments/bsm1_scoreboard/settings.py",
             "if (q.controller, q.cascade, q.trained) == (r.controller, r.cascade, r.trained):", "if False:",
             ("tests/test_trust.py",)),
    Mutation("a NaN info value passes", "plant/simulation/contract.py",
             "or not math.isfinite(float(value)):", "or math.isinf(float(value)):",
             ("tests/test_controller_contract.py",)),
    Mutation("the ETA at one pace for every run", "experiments/core/progress.py",
             "left += remaining / rates.get(job, pace)", "left += remaining / (sum(rates.values()) / len(rates))",
             ("tests/test_trust.py",)),
    Mutation("a finished run's rate diluted by the time since it ended", "experiments/core/progress.py",
             "        return self.done[job] - v0, self.latest[job] - t0",
             "        return self.done[job] - v0, self.clock() - t0", ("tests/test_trust.py",)),
    # the integration method (issue 38)
    Mutation("RK4 at the edge of its stability", "plant/simulation/solver.py",
             "    steps_per_interval: int = 90\n", "    steps_per_interval: int = 45\n",
             ("tests/test_integration_methods.py", "tests/test_reference.py")),
    Mutation("RK4's third stage from the first", "plant/simulation/solver.py",
             "k3 = f(x + h / 2 * k2, t + h / 2, e_mid)", "k3 = f(x + h / 2 * k1, t + h / 2, e_mid)",
             ("tests/test_integration_methods.py", "tests/test_reference.py")),
    Mutation("RK4's stages weighted as the midpoint rule's", "plant/simulation/solver.py",
             "return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)", "return x + h * k2",
             ("tests/test_integration_methods.py",)),
    # the BSM2 digester
    Mutation("ADM1 digester: gas outflow at P_atm instead of the headspace pressure", "plant/units/adm1.py",
             "q_gas_head = params.k_p_m3_d_bar * ca.fmax(P_gas - params.P_atm_bar, 0.0)",
             "q_gas_head = params.k_p_m3_d_bar * ca.fmax(P_gas - params.P_atm_bar, 0.0) * P_gas / params.P_atm_bar",
             ("tests/test_bsm2_digester.py",)),
    Mutation("ADM1 digester: propionate uptake yields 0.6 acetate", "plant/units/adm1.py",
             "+ (1 - p.Y_pro) * 0.57 * r[9] - r[10]),", "+ (1 - p.Y_pro) * 0.6 * r[9] - r[10]),",
             ("tests/test_bsm2_digester.py",)),
    Mutation("ADM1 digester: valerate ion left out of the charge balance", "plant/units/adm1.py",
             "- S_bu_ion / 160.0 - S_va_ion / 208.0", "- S_bu_ion / 160.0",
             ("tests/test_bsm2_digester.py",)),
    Mutation("ADM1 digester: decay returns nitrogen at the biomass content", "plant/units/adm1.py",
             "+ (p.N_bac - p.N_xc) * decay", "+ 0.0 * decay", ("tests/test_bsm2_digester.py",)),
    Mutation("ASM2ADM: biomass nitrogen not taken into proteins", "plant/units/interfaces.py",
             "xpr2 = ca.if_else(enough, bio_N / f.f_N_aa + take, bio - bio_inert)",
             "xpr2 = ca.if_else(enough, take, bio - bio_inert)", ("tests/test_bsm2_units.py",)),
    Mutation("ADM2ASM: alkalinity from the adjusted S_IN", "plant/units/interfaces.py",
             "+ y[\"S_IC\"] * a[\"co2\"] + y[\"S_IN\"] * a[\"IN\"])", "+ y[\"S_IC\"] * a[\"co2\"] + S_IN * a[\"IN\"])",
             ("tests/test_bsm2_units.py",)),
    Mutation("thickener: effluent solids not thinned by the flow ratio", "plant/units/separators.py",
             "f_over = (1.0 - params.TSS_removal) * q_in / q_over", "f_over = 1.0 - params.TSS_removal",
             ("tests/test_bsm2_units.py",)),
    Mutation("primary clarifier: retention time in hours where minutes are meant", "plant/units/primary.py",
             "ca.log(t_h_d * 24 * 60)", "ca.log(t_h_d * 24)", ("tests/test_bsm2_units.py",)),
    Mutation("BSM2 line: KLa without its temperature correction", "plant/bsm2/steady_state.py",
             "*(k * kla_factor(T_C) for k in line.KLa_d)", "*(k for k in line.KLa_d)", ("tests/test_bsm2_units.py",)),
    Mutation("BSM2 line: the carbon dose left out", "plant/bsm2/steady_state.py",
             "fed = with_carbon(inflow, carbon)", "fed = with_carbon(inflow, CarbonDosing(Q_m3_d=0.0))",
             ("tests/test_bsm2_units.py",)),
    Mutation("BSM2 OCI: the BSM1 sludge weight 5", "plant/bsm2/evaluation.py",
             "    oci_sludge_weight: float = 3.0", "    oci_sludge_weight: float = 5.0", ("tests/test_bsm2_units.py",)),
    Mutation("BSM2 plant: the dewatering's reject water not returned", "plant/bsm2/steady_state.py",
             "        new = [te, de]", "        new = [te, {**de, 'Q': 0.0}]", ("tests/test_bsm2_units.py",)),
    Mutation("BSM2 dynamic: the digester fed without the primary sludge", "plant/bsm2/system.py",
             "    Q_ad = primary.f_PS * Q_p + tu[\"Q\"]", "    Q_ad = tu[\"Q\"]", ("tests/test_bsm2_dynamic.py",)),
    Mutation("BSM2 dynamic: return sludge at the primary effluent's temperature", "plant/bsm2/system.py",
             "T_in = (q_as * T_p + (Q_a + Q_r) * T_tanks[-1]) / Q_tank", "T_in = T_p",
             ("tests/test_bsm2_dynamic.py",)),
    Mutation("BSM2 bypass threshold moved to 65000 m3/d", "plant/bsm2/parameters.py",
             "Q_BYPASS_M3_D = 60000.0", "Q_BYPASS_M3_D = 65000.0", ("tests/test_bsm2_closed_loop.py",)),
    Mutation("BSM2 closed loop: KLa5 at the full command", "plant/bsm2/control.py",
             "KLA_GAINS = ((3, 1.0), (4, 1.0), (5, 0.5))", "KLA_GAINS = ((3, 1.0), (4, 1.0), (5, 1.0))",
             ("tests/test_bsm2_closed_loop.py",)),
    Mutation("BSM2 timer: Q_w switches a day late", "plant/bsm2/control.py",
             "(182.0, 450.0)", "(183.0, 450.0)", ("tests/test_bsm2_closed_loop.py",)),
    Mutation("BSM2 energy: aeration from the line's constant KLa in closed loop", "plant/bsm2/evaluation.py",
             'if f"KLa{k + 1}_d" in samples.output_names', 'if False', ("tests/test_bsm2_closed_loop.py",)),
    Mutation("deep RL: episode sets never compared", "experiments/rl_training/episodes.py",
             "            shared = _shared(sets[a], sets[b])", "            shared = []",
             ("tests/test_rl_protocol.py",)),
    Mutation("deep RL: the reward baseline's shadow plant follows the agent", "experiments/gym/env.py",
             "shadow = self._shadow.advance(self._shadow_op)", "shadow = self._shadow.advance(operation)",
             ("tests/test_rl_protocol.py",)),
    Mutation("deep RL: PPO on the raw box", "experiments/rl_training/settings.py",
             'norm = {"normalized_actions": True} if self.algo == "ppo" else {}', "norm = {}",
             ("tests/test_rl_protocol.py",)),
    Mutation("deep RL: the crossed bootstrap resamples the training seeds only", "experiments/rl_training/analysis.py",
             "rows, cols = rng.integers(0, n, n), rng.integers(0, m, m)",
             "rows, cols = rng.integers(0, n, n), np.arange(m)",
             ("tests/test_rl_protocol.py",)),
)

def _copy(dst: Path) -> None:
    ignore = shutil.ignore_patterns(".git", "reports", "__pycache__", "*.egg-info", ".pytest_cache", ".ruff_cache")
    shutil.copytree(ROOT, dst, ignore=ignore)


def run(mutations, verbose: bool = False) -> list[tuple[str, str, float]]:
    out = []
    with tempfile.TemporaryDirectory(prefix="wwtp_mutants_") as tmp:
        base = Path(tmp) / "clean"
        _copy(base)
        for m in mutations:
            work = Path(tmp) / "mutant"
            if work.exists():
                shutil.rmtree(work)
            shutil.copytree(base, work)
            target = work / m.path
            text = target.read_text()
            if text.count(m.old) != 1:
                out.append((m.name, f"stale (snippet found {text.count(m.old)} times in {m.path})", 0.0))
                print(f"{'STALE':8s} {m.name}", flush=True)
                continue
            target.write_text(text.replace(m.old, m.new))
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *m.tests],
                                  cwd=work, capture_output=True, text=True)
            dt = time.perf_counter() - t0
            status = "killed" if proc.returncode != 0 else "SURVIVED"
            out.append((m.name, status, dt))
            print(f"{status:8s} {m.name}  ({dt:.0f} s; {' '.join(m.tests)})", flush=True)
            if verbose or status == "SURVIVED":
                print("   " + "\n   ".join(proc.stdout.strip().splitlines()[-3:]), flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", help="run only mutations whose name contains one of these words")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTATIONS if not args.only or any(w.lower() in m.name.lower() for w in args.only)]
    if args.list:
        for m in chosen:
            print(f"{m.name}: {m.path} -> {' '.join(m.tests)}")
        return 0
    results = run(chosen, args.verbose)
    survived = [r for r in results if r[1] != "killed"]
    print(f"\n{len(results) - len(survived)} of {len(results)} mutations killed")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
