"""The comparison's figures, from the loaded runs and the table rows only."""
from __future__ import annotations

import numpy as np

from ..core.pages import plt
from .analysis import per_step
from .settings import ComparisonSettings


def _colors(n: int):
    return plt.cm.tab10(np.arange(n) % 10)


def figure_cost_eqi(settings: ComparisonSettings, rows: list[dict]):
    """Operation cost and EQI of every controller, relative to the reference controller, per scenario."""
    ctrls, scen = settings.controller_keys, settings.scenario_keys
    ref_key = settings.reference
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    width = 0.8 / len(ctrls)
    colors = _colors(len(ctrls))
    by = {(r["scenario"], r["controller"]): r for r in rows}
    for k, c in enumerate(ctrls):
        cost = [100 * (by[s, c]["cost_EUR_d"] / by[s, ref_key]["cost_EUR_d"] - 1) for s in scen]
        eqi = [100 * (by[s, c]["EQI_kgPU_d"] / by[s, ref_key]["EQI_kgPU_d"] - 1) for s in scen]
        x = np.arange(len(scen)) + (k - (len(ctrls) - 1) / 2) * width
        axes[0].bar(x, cost, width, color=colors[k], label=settings.label(c))
        axes[1].bar(x, eqi, width, color=colors[k], label=settings.label(c))
    ref = settings.label(ref_key)
    for ax, what in zip(axes, ("operation cost", "EQI"), strict=True):
        ax.set_xticks(np.arange(len(scen)), [by[s, ref_key]["scenario_title"] for s in scen])
        ax.axhline(0, color="black", lw=0.8)
        ax.set_ylabel(f"{what} against {ref} [%]")
        ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, ncol=min(7, len(ctrls)), loc="upper center", bbox_to_anchor=(0.5, 0.95),
               frameon=False)
    fig.suptitle(f"Operation cost and effluent quality index (lower is better), relative to {ref}")
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    return fig


def setpoint_window(settings: ComparisonSettings) -> tuple:
    """(scenario, (t_a, t_b)) of the set-point figure: two days of the rain week from its second day
    (or of the first scenario), within the evaluated window."""
    s = "rain" if "rain" in settings.scenario_keys else settings.scenario_keys[0]
    sw = settings.scenario(s)
    a = sw.t0_d + 1.0 if sw.days > 1.0 else sw.t0_d
    return s, (a, min(sw.t1_d, a + 2.0))


def _plot_setpoint(ax, settings: ComparisonSettings, key: str, r, a: float, b: float, color, lw: float) -> tuple:
    """Step-plot controller ``key``'s tank-5 DO set-point of run ``r`` over [a, b) [d] on ``ax``;
    returns the run's step times [d] and the mask of those in the window."""
    t = r.t_d[:r.n_steps]
    m = (t >= a - 1e-9) & (t < b - 1e-9)
    ax.step(t[m], per_step(r, "DO5_setpoint_g_m3")[m], where="post", color=color, lw=lw, label=settings.label(key))
    for tank, style in ((3, "--"), (4, ":")):  # the other tanks a controller on every handle sets
        if tank in settings.controller(key).do_tanks:
            ax.step(t[m], per_step(r, f"DO{tank}_setpoint_g_m3")[m], where="post", color=color, lw=lw, ls=style,
                    label=f"{settings.label(key)}, tank {tank}")
    return t, m


def figure_setpoints(settings: ComparisonSettings, results: dict, rows: list[dict]):
    """DO set-points and tank-5 NH4 of every controller over two days of one scenario."""
    scenario, (a, b) = setpoint_window(settings)
    title = next(r["scenario_title"] for r in rows if r["scenario"] == scenario)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    colors = _colors(len(settings.controller_keys))
    for k, c in enumerate(settings.controller_keys):
        r = results[(scenario, c)]
        t, m = _plot_setpoint(ax1, settings, c, r, a, b, colors[k], 1.4)
        ax2.plot(t[m], per_step(r, "tank5.S_NH")[m], color=colors[k], lw=1.2)
    ax1.set_ylabel("DO set-point, tank 5 [g O2/m3]")
    ax2.set_ylabel("NH4 (S_NH), tank 5 [g N/m3]")
    ax2.set_xlabel("time [d]")
    ax1.legend(fontsize=8, ncol=min(6, len(settings.controller_keys)), loc="lower center",
               bbox_to_anchor=(0.5, 1.0), frameon=False)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.suptitle(f"DO set-points of all controllers, days {a:g}-{b:g} of the {title}")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return fig


def price_window(settings: ComparisonSettings) -> tuple:
    """(scenario, (t_a, t_b)) of the price figure: the first week [d] of the first scenario's evaluated
    window (all of it where shorter)."""
    s = settings.scenario_keys[0]
    sw = settings.scenario(s)
    return s, (sw.t0_d, min(sw.t1_d, sw.t0_d + 7.0))


def figure_price_week(settings: ComparisonSettings, results: dict, rows: list[dict]):
    """Under a time-varying tariff: the energy price [EUR/kWh], every controller's tank-5 DO set-point
    (and those of tanks 3 and 4 where it sets them) [g O2/m3] and its energy use [kWh/d] over one week
    of one scenario, on one time axis; None under a flat tariff (nothing to shift against)."""
    if settings.cost.flat_price_EUR_kWh is not None:
        return None
    scenario, (a, b) = price_window(settings)
    title = next(r["scenario_title"] for r in rows if r["scenario"] == scenario)
    tariff = settings.cost.energy_tariff
    fig, (ax0, ax1, ax2) = plt.subplots(3, 1, figsize=(11, 8.5), sharex=True,
                                        gridspec_kw={"height_ratios": (1, 1.4, 1.4)})
    grid = np.linspace(a, b, int(round((b - a) * 24 * 4)) + 1)  # every 15 min
    ax0.step(grid, np.asarray(tariff.price_at(grid), float), where="post", color="black", lw=1.2)
    ax0.set_ylabel("energy price [EUR/kWh]")
    colors = _colors(len(settings.controller_keys))
    for k, c in enumerate(settings.controller_keys):
        r = results[(scenario, c)]
        t, m = _plot_setpoint(ax1, settings, c, r, a, b, colors[k], 1.0)
        used = np.asarray(r.steps["energy_kWh"], float)[:r.n_steps][m] / r.dt_d  # kWh per step -> kWh/d
        per_hour = max(1, int(round(1 / 24 / r.dt_d)))
        n_h = used.size // per_hour  # each whole hour's mean, so that the curves stay legible
        hourly = used[:n_h * per_hour].reshape(n_h, per_hour).mean(axis=1)
        ax2.step(t[m][:n_h * per_hour:per_hour], hourly, where="post", color=colors[k], lw=1.0)
    multi = any(settings.controller(c).do_tanks != (5,) for c in settings.controller_keys)
    ax1.set_ylabel("DO set-point [g O2/m3]\n(tank 5; tanks 3, 4 dashed, dotted)" if multi
                   else "DO set-point, tank 5 [g O2/m3]")
    ax2.set_ylabel("energy used (hourly mean) [kWh/d]")
    ax2.set_xlabel("time [d]")
    ax1.legend(fontsize=8, ncol=min(6, len(settings.controller_keys)), loc="lower center",
               bbox_to_anchor=(0.5, 1.0), frameon=False)
    for ax in (ax0, ax1, ax2):
        ax.grid(alpha=0.3)
    short = tariff.describe().split(" (")[0]  # the tariff's name without its details (the set-up page has them)
    fig.suptitle(f"Set-points and energy use against the price ({short}), days {a:g}-{b:g} of the {title}")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return fig


__all__ = ["figure_cost_eqi", "figure_setpoints", "setpoint_window", "figure_price_week", "price_window"]
