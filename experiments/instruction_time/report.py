"""The study's outputs from the store: figures (PNG + PDF), the table (CSV) and the PDF report.

Every set-up line of the report is generated from the settings of the runs it shows (the store
returns a run only for exactly the settings asked for), never from defaults.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from plant.bsm1.model import INPUT_NAMES
from plant.bsm1.parameters import EvaluationParameters, PlantParameters
from plant.economics.cost import COST_FORMS
from plant.inputs.weather import WeatherSettings

from ..core.pages import (
    PdfPages,
    add_figure_pages,
    docs_table,
    git_commit,
    save_figure,
    sensor_line,
    table_page,
    text_page,
)
from ..core.paths import shown
from ..core.store import Store, settings_key
from ..setups.itpi import ITPIStudySettings
from ..setups.presets import paper_departures
from .analysis import behaviour, findings, instruction_days_of, policy_summary, summary_table, write_table_csv
from .figures import FIGURES
from .run import load_study

_LIMITS = dict(EvaluationParameters().limits_g_m3)  # the limits the BSM1 evaluation of every run used


def plot(settings: ITPIStudySettings, store: Store, out_dir: Path, seeds=None, command: str = "") -> dict:
    """Figures, table and report of the study from the store only; returns {name: path(s)}."""
    seeds = list(range(settings.seeds)) if seeds is None else list(seeds)
    study = load_study(settings, store, seeds)  # every run of those seeds, or an error naming each one missing
    out_dir = Path(out_dir)
    rows = summary_table(study)
    table_path = out_dir / "data" / "instruction_time" / "table.csv"
    write_table_csv(rows, table_path)
    outputs = {"table": table_path}
    figs = {}
    for name, make in FIGURES.items():
        figs[name] = make(study, settings)
        outputs[name] = save_figure(figs[name], out_dir / "figures", name)
    report_path = out_dir / "instruction_time.pdf"
    with PdfPages(report_path) as pdf:
        write_report(pdf, study, rows, figs, settings, list(seeds), store, table_path, command)
    outputs["report"] = report_path
    columns, body = table_rows(rows)
    outputs["docs table"] = docs_table(out_dir, "instruction_time", [(
        f"Totals over {settings.days} days per arm (mean ± sd over {len(seeds)} seed(s)); preset {settings.preset}, "
        f"cost form {settings.cost.form}", columns, body)], command,
        notes=[f"Findings: {f}" for f in _finding_lines(study, settings)])
    return outputs


def _finding_lines(study: dict, settings: ITPIStudySettings) -> list[str]:
    """One line per finding of the paper checked on these runs (``analysis.findings``)."""
    return [f"{f['paper']} **{f['status']}**: {f['ours']}" for f in findings(study, settings.days)]


def _fmt(ms, digits=1, signed=False) -> str:
    m, sd = ms
    f = f"{{:{'+' if signed else ''}.{digits}f}}"
    return f.format(m) + (f" ± {sd:.{digits}f}" if sd else "")


def _pi_line(name: str, p, mv: str, unit: str) -> str:
    return (f"{name}: K = {p.K:g} {unit}, Ti = {p.Ti_d:g} d ({p.Ti_d * 1440:.2f} min), Tt = {p.Tt_d:g} d, "
            f"offset {p.offset:g}, {mv} limited to [{p.u_min:g}, {p.u_max:g}]")


def _changed(obj, default) -> str:
    """The fields of ``obj`` that differ from ``default`` (one line), or 'the BSM1 defaults'."""
    diffs = [f"{f.name} = {getattr(obj, f.name)!r}" for f in dataclasses.fields(obj)
             if getattr(obj, f.name) != getattr(default, f.name)]
    return "; ".join(diffs) if diffs else "the BSM1 defaults"


def setup_sections(settings: ITPIStudySettings, seeds: list, store: Store, command: str = "") -> list:
    """The report's first page, from the settings that ran."""
    plant = settings.plant
    loops, solver = plant.loops, plant.solver
    cost = settings.cost
    ws: WeatherSettings = settings.weather
    agent = settings.agent_settings()
    op = settings.operator_settings()
    fines = [f"{n}: {f.da:g} EUR/kg below the limit, at the limit a jump of {f.b0:g} EUR per 1000 m3, "
             f"{f.db:g} EUR/kg above it; limit {f.limit:g} g N/m3" for n, f in
             (("S_NH", cost.fine_S_NH), ("N_tot", cost.fine_N_tot))]
    block = ("one draw per day" if ws.block_days == 1 else f"one draw per {ws.block_days}-day block")
    arms = []
    for name, s in settings.arms:
        d = instruction_days_of(name)
        if name == "operator" or d is not None:
            continue
        arms.append(f"{name}: {s.describe()}")
    sections = [
        ("What this is", "A reproduction, on the wwtp-bench BSM1 plant, of the study of Hernandez-del-Olmo, "
         "Gaudioso, Dormido and Duro, 'Tackling the start-up of a reinforcement learning agent for the "
         "control of wastewater treatment plants': an ITPI Q-learning agent that first learns from a "
         "rule-based operator for an instruction time and then acts itself, against the operator alone. "
         f"Arms: {', '.join(settings.arm_names)}; {settings.days} simulated days each. Environment preset: "
         f"{settings.preset}" + (" (the authors' set-up as far as it is public)" if settings.preset == "paper"
                                 else "") + "."),
        ("Plant", [
            f"IWA BSM1: five ASM1 reactors ({', '.join(f'{v:g}' for v in plant.params.volumes_m3)} m3), "
            f"{plant.params.settler.n_layers}-layer Takacs settler, CasADi model integrated with "
            f"{solver.describe()}. Plant parameters: "
            f"{_changed(plant.params, PlantParameters())}.",
            _pi_line("DO loop of tank 5 (KLa5 from S_O,5)", loops.do_tank5, "KLa5", "(1/d)/(g/m3)") + ".",
            _pi_line("Nitrate loop of tank 2 (Q_a from S_NO,2)", loops.nitrate_tank2, "Q_a", "(m3/d)/(g/m3)")
            + ", set-point 1 g N/m3.",
            sensor_line(plant.instrumentation, "the DO and nitrate loops act on theirs; the agent reads its two "
                        "signals from them; the operator sees the weather label"),
            f"The controllers set the DO set-point of tank 5 every 15 min (plant inputs {', '.join(INPUT_NAMES)}).",
            f"Initial state: the steady state with DO set-point {settings.start_do_setpoint_g_m3:g} g/m3 on the mean "
            f"influent of the first {settings.start_mean_days:g} days, the same for every arm of a seed."]),
        ("Influent and weather", [
            f"Each run: {settings.scenario(seeds[0]).describe()}; 15-min steps."
            + (" The official files are the BSM1 files shipped in plant/data/bsm1 (provenance in its README)."
               if settings.official_influent else " The built-in BSM1-calibrated influent needs no files."),
            (f"Weather label per {block.removeprefix('one draw per ')}: dry {ws.p_dry:.0%}, rain {ws.p_rain:.0%}, "
             f"storm {ws.p_storm:.0%}; the operator changes its set-point with the label"
             + (", so it holds the wet set-point over whole blocks whose influent is dry most of the time."
                if ws.block_days > 1 else ".")),
            f"Seeds {', '.join(map(str, seeds))}: the seed sets the weather and the agents' exploration; every "
            "arm of a seed sees the same weather and influent."]),
        (f"Operation cost (the agent's reward), form: {cost.form}", [
            f"Energy (BSM1 aeration, pumping and mixing energy) {cost.energy_price_text()}, sludge "
            f"at {cost.price_sludge_EUR_kg:g} EUR/kg SS, effluent fines:"] + fines + [
            f"Form {cost.form}: {COST_FORMS[cost.form]}."
            + " Each 15-min step is charged the trapezoid of its start and end cost rates."]),
        ("Operator and agent", [
            "Operator: DO set-point " + ", ".join(f"{v:.2f} g/m3 in {w}" for w, v in op.setpoints_g_m3.items())
            + " weather; the only controller that sees the weather."]
         + ([f"ITPI agent: state {agent.location.description} ({', '.join(agent.signals)}), "
             f"actions {agent.actions_g_m3} g/m3, "
             f"Q(s, a) = sum_(i,j<=2) alpha_ij[a] (NH4/{agent.nh4_scale_g_m3:g})^i (O2/{agent.o2_scale_g_m3:g})^j "
             f"(9 weights per action, start at 0), off-policy Q-learning with gamma = {agent.gamma}, normalised "
             f"LMS step {agent.step:g}, epsilon-greedy exploration {agent.epsilon:g} after the instruction, "
             f"divergence guard at |weight| > {agent.max_weight:g} EUR; instructed by an operator with "
             + ", ".join(f"{v:.2f}" for v in agent.operator.setpoints_g_m3.values()) + " g/m3."]
            if agent is not None else [])
         + [f"Beyond the paper: {a}." for a in arms]),
        ("Departures from the authors' public model that remain", paper_departures(settings)),
        ("Provenance", [f"Built from commit {git_commit()}" + (f"; {command}" if command else "") + ".",
                        f"Every number in this report is computed from the stored runs in {shown(store.root)} "
                        f"(study key {settings_key(settings)[:12]}; each run stored under the hash of its whole "
                        "settings)."]),
    ]
    return sections


def _noise_line(rows: list[dict]) -> str:
    sds = [r["saving_kEUR"][1] * 1e3 for r in rows if instruction_days_of(r["setting"]) is not None]
    means = [abs(r["saving_kEUR"][0]) * 1e3 for r in rows if instruction_days_of(r["setting"]) is not None]
    if not sds or max(sds) == 0:
        return "One seed: no seed spread to judge the differences by."
    return (f"Seed spread: the agents' saving against the operator varies by {min(sds):.0f}-{max(sds):.0f} "
            f"EUR (sd over seeds) for mean savings of {min(means):.0f}-{max(means):.0f} EUR in size; differences "
            "of that order are noise, whatever status the rule gives them.")


def table_rows(rows: list[dict]) -> tuple[list, list]:
    """(columns, body) of the report's table: the strings it shows, from ``summary_table`` rows."""
    columns = ["arm", "total cost\n[kEUR]", "saving\n[kEUR]", "saving\n[%]",
               "saving,\n2nd half\n[kEUR]", "energy\n[kEUR]", "sludge\n[kEUR]", "fines\n[kEUR]",
               "EQI\n[kg PU/d]", f"S_NH > {_LIMITS['S_NH']:g}\n[% time]", f"N_tot > {_LIMITS['N_tot']:g}\n[% time]",
               "mean DO s.p.\n[g/m3]", "shares\nE/S/F\n[%]"]
    body = [[r["label"], _fmt(r["total_cost_kEUR"]), _fmt(r["saving_kEUR"], 1, True),
             _fmt(r["saving_percent"], 2, True), _fmt(r["saving_year2_kEUR"], 1, True),
             _fmt(r["energy_kEUR"]), _fmt(r["sludge_kEUR"]), _fmt(r["fines_kEUR"]), _fmt(r["EQI_kgPU_d"], 0),
             _fmt(r["S_NH_violation_percent"], 1), _fmt(r["N_tot_violation_percent"], 1),
             _fmt(r["mean_DO_setpoint_g_m3"], 2),
             "/".join(f"{r[f'{k}_share_percent'][0]:.0f}" for k in ("energy", "sludge", "fines"))] for r in rows]
    return columns, body


def policy_lines(summary: list[dict]) -> list[str]:
    """The policy analysis as report lines, one per agent and snapshot."""
    if not summary:
        return ["No agent with stored policy snapshots in this study."]
    lines = ["At the states each agent visited in the period before each snapshot (all seeds pooled): the median "
             "spread of its Q-values over the actions, against the standard deviation of its TD error in that "
             "period; the share of states whose greedy action changes when NH4 is set to its median (O2 kept); "
             "and the share of states at which each action is greedy."]
    for r in summary:
        ratio = r["q_spread_EUR"] / r["td_sd_EUR"] if r["td_sd_EUR"] > 0 else float("nan")
        lines.append(f"{r['label']}, days {r['from_d']:g}-{r['t_d']:g}: Q spread {r['q_spread_EUR']:.3g} EUR vs TD "
                     f"error sd {r['td_sd_EUR']:.3g} EUR (ratio {ratio:.2g}); acts on NH4 at "
                     f"{r['nh4_sensitive_percent']:.0f} % of states; greedy actions "
                     + "/".join(f"{x:.0f}" for x in r["actions_percent"]) + " %.")
    return lines


def write_report(pdf, study: dict, rows: list[dict], figs: dict, settings: ITPIStudySettings, seeds: list,
                 store: Store, table_path: Path, command: str = "") -> None:
    days = settings.days
    text_page(pdf, "ITPI study: instruction time of an RL aeration agent",
              setup_sections(settings, seeds, store, command), fontsize=9.0, width_chars=100)
    add_figure_pages(pdf, figs)
    columns, body = table_rows(rows)
    n = len(seeds)
    table_page(pdf, f"Totals over {days} days per arm (mean ± sd over {n} seed(s))", columns, body, notes=[
        "Saving: operator's cost minus the arm's (positive = cheaper than the operator), per seed, then "
        f"averaged. EQI and violation times are BSM1 criteria over the whole {days} days (15-min samples), with "
        "the BSM1 effluent limits.",
        f"Cost form: {settings.cost.form} ({COST_FORMS[settings.cost.form]}). Shares: energy / sludge / fines "
        f"in the arm's total cost. The same data as {shown(table_path)}."])
    agent = settings.agent_settings()
    fnd = findings(study, days)
    learned = behaviour(study, days, agent.actions_g_m3) if agent is not None else []
    text_page(pdf, "Our findings beside the paper's", [
        (f"{k + 1}. {f['status'].upper()}", [f"Paper: {f['paper']}", f"Ours: {f['ours']}"])
        for k, f in enumerate(fnd)] + [("What the agents learned (beyond the paper)", learned)] + [
        ("Does the agent act on NH4? (the paper's Fig. 9 question; figure: greedy policy maps)",
         policy_lines(policy_summary(study, settings)))] + [
        ("How to read these", [
            "Reproduced / partly / not reproduced is decided by the code from the numbers shown, with the rule "
            "in experiments/instruction_time/analysis.py (findings); 'partly' means the direction holds on the "
            "mean but not in every seed, or only part of the stated order holds.",
            _noise_line(rows)])], fontsize=9.0, width_chars=100)


__all__ = ["plot", "setup_sections", "table_rows", "policy_lines", "write_report"]
