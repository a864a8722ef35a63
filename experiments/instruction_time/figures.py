"""The study's figures, from the loaded study only."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from plant.inputs.influent import STEPS_PER_DAY

from .analysis import (
    YEAR_D,
    daily,
    greedy_map,
    instruction_days_of,
    label_of,
    periods,
    saving_vs_operator,
    windows_d,
    yearly_moving_average,
)


def _style(setting: str) -> dict:
    d = instruction_days_of(setting)
    if setting == "operator":
        return dict(color="black", lw=1.6, ls="--", label=label_of(setting), zorder=5)
    if d is None:  # constant set-point baselines: grey dotted (low) to brown dash-dot (high)
        high = setting.startswith("fixed_") and float(setting[6:]) >= 1.5
        return dict(color="#8c564b" if high else "0.5", lw=1.1, ls="-." if high else ":",
                    label=label_of(setting), zorder=1)
    return dict(color=plt.cm.viridis(0.9 * (d / 365) ** 0.5), lw=0.8 + 2.6 * d / 365, ls="-",  # sqrt: 0 and 30 d apart
                label=label_of(setting), zorder=2)


def figure_weather(study: dict, settings):
    days = settings.days
    w = study["operator"]["weather"][0][::STEPS_PER_DAY]
    years = max(1, -(-days // YEAR_D))
    fig, axes = plt.subplots(years, 1, figsize=(11, 2.2 * years + 0.8), squeeze=False)
    colors = np.array(["#e8c468", "#4a90d9", "#7b3fa0"])
    for y, ax in enumerate(axes[:, 0]):
        k = np.arange(y * YEAR_D, min(days, (y + 1) * YEAR_D))
        ax.step(k + 1, w[k], where="post", color="0.6", lw=0.6)
        ax.scatter(k + 0.5, w[k], c=colors[w[k]], s=7, marker="s", lw=0)
        ax.set_yticks([0, 1, 2], ["dry", "rain", "storm"])
        ax.set_ylim(-0.5, 2.5)
        ax.set_xlim(y * YEAR_D, min(days, (y + 1) * YEAR_D))
        share = [100 * np.mean(w[k] == i) for i in range(3)]
        ax.set_title(f"year {y + 1}: dry {share[0]:.0f} %, rain {share[1]:.0f} %, storm {share[2]:.0f} % of days",
                     fontsize=9, loc="left")
        ax.grid(axis="x", alpha=0.3)
    axes[-1, 0].set_xlabel("time [d]")
    ws = settings.weather
    block = "one draw per day" if ws.block_days == 1 else f"one draw per {ws.block_days}-day block"
    fig.suptitle(f"Weather of the {days} simulated days (seed 0; {block}: dry {ws.p_dry:.0%}, rain {ws.p_rain:.0%}, "
                 f"storm {ws.p_storm:.0%})")
    fig.tight_layout()
    return fig


def figure_moving_average(study: dict, settings):
    days = settings.days
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.8))
    t = np.arange(1, days + 1)
    avg = {s: yearly_moving_average(daily(d["cost_EUR"])).mean(axis=0) for s, d in study.items()}
    for ax, (a, b, title) in zip(axes, windows_d(days), strict=True):
        a = max(a, min(7, days // 10))  # the first days' average is mostly the initial transient
        m = (t > a) & (t <= b)
        for s in study:
            ax.plot(t[m], avg[s][m], **_style(s))
        ax.set_title(f"{title} (days {a}-{b})", fontsize=10)
        ax.set_xlabel("time [d]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("yearly moving average of the operation cost [EUR/d]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8.5, frameon=False)
    n = len(study["operator"]["cost_EUR"])
    fig.suptitle(f"Operation cost, mean over the last 365 days (fewer before day 365), mean of {n} seed(s)")
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


def weather_change_day(weather_daily: np.ndarray, after_d: int = 400) -> int:
    """First day at or after ``after_d`` whose weather differs from the day before (dry to wet if any)."""
    for k in range(max(after_d, 1), weather_daily.size):
        if weather_daily[k - 1] == 0 and weather_daily[k] != 0:
            return k
    for k in range(1, weather_daily.size):
        if weather_daily[k] != weather_daily[k - 1]:
            return k
    return weather_daily.size // 2


def figure_weather_change(study: dict, settings, agents=("itpi_0d", "itpi_180d")):
    days = settings.days
    agents = [a for a in agents if a in study]
    w = study["operator"]["weather"][0]
    k = weather_change_day(w[::STEPS_PER_DAY], after_d=400 if days >= 410 else days // 2)
    a, b = max(0, (k - 2) * STEPS_PER_DAY), min(days, k + 3) * STEPS_PER_DAY
    t = np.arange(a, b) / STEPS_PER_DAY
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for ax in (ax1, ax2):
        wet = w[a:b] != 0
        ax.fill_between(t, 0, 1, where=wet, transform=ax.get_xaxis_transform(), color="#4a90d9",
                        alpha=0.12, step="post", lw=0)
        ax.grid(alpha=0.3)
    names = {1: "rain", 2: "storm"}
    ax1.text(k + 0.05, 0.97, f"{names.get(int(w[k * STEPS_PER_DAY]), 'wet')} from day {k}",
             transform=ax1.get_xaxis_transform(), va="top", fontsize=9, color="#2a5d9a")
    for s in ["operator"] + agents:
        st = _style(s)
        st["lw"] = min(st["lw"], 1.8)
        ax1.step(t, study[s]["DO_setpoint"][0, a:b], where="post", **st)
        ax2.plot(t, study[s]["S_NH5"][0, a:b], **dict(st, label=None))
    ax1.set_ylabel("DO set-point, tank 5 [g O2/m3]")
    ax1.set_ylim(1.0, 2.05)
    ax2.set_ylabel("NH4 (S_NH), tank 5 [g N/m3]")
    ax2.set_xlabel("time [d]")
    ax1.legend(loc="upper left", fontsize=8.5, ncol=3)
    fig.suptitle(f"Around a weather change in {periods(days)['second']} (seed 0, days {a // STEPS_PER_DAY}-"
                 f"{b // STEPS_PER_DAY}; shaded: rain or storm)")
    fig.tight_layout()
    return fig


def figure_cumulative_saving(study: dict, settings):
    days = settings.days
    fig, ax = plt.subplots(figsize=(11, 6))
    t = np.arange(1, days + 1)
    for s in study:
        if s == "operator":
            continue
        sav = saving_vs_operator(study, s) / 1e3
        st = _style(s)
        ax.plot(t, sav.mean(axis=0), **st)
        if sav.shape[0] > 1:
            ax.fill_between(t, sav.min(axis=0), sav.max(axis=0), color=st["color"], alpha=0.15, lw=0)
        d = instruction_days_of(s)
        if d:
            ax.plot(d, sav.mean(axis=0)[int(d) - 1], "o", color=st["color"], ms=5)
    ax.axhline(0, color="black", lw=1.2, ls="--", label="operator (reference)")
    ax.set_xlabel("time [d]")
    ax.set_ylabel("cumulative cost saved against the operator [kEUR]")
    n = len(study["operator"]["cost_EUR"])
    band = f"; band: min-max over {n} seeds" if n > 1 else ""
    ax.set_title(f"Cumulative saving (mean of {n} seed(s){band}; dots: end of the instruction)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8.5, ncol=3, loc="lower left")
    fig.tight_layout()
    return fig


def policy_arms(study: dict) -> list[str]:
    """The agents whose policy the map shows: no instruction and the longest instruction up to 180 d
    (the paper's best group), where stored."""
    agents = [s for s in study if instruction_days_of(s) is not None and study[s]["snapshots"][0]]
    if not agents:
        return []
    long = [s for s in agents if 0 < instruction_days_of(s) <= 180]
    picked = [s for s in agents if instruction_days_of(s) == 0][:1] + (long[-1:] if long else [])
    return picked or agents[:1]


def figure_policy(study: dict, settings, seed: int = 0):
    """The greedy policy over the (NH4, O2) plane at each snapshot (the end of each year), coloured by
    action, with the states visited in the period before it (seed ``seed``)."""
    agent = settings.agent_settings()
    arms = policy_arms(study) if agent is not None else []
    if not arms:
        fig, ax = plt.subplots(figsize=(6, 2))
        ax.text(0.5, 0.5, "no agent with stored policy snapshots", ha="center", va="center")
        ax.axis("off")
        return fig
    first, o2 = agent.signals
    times = sorted({float(t) for t in study[arms[0]]["snapshots"][seed]})
    fig, axes = plt.subplots(len(arms), len(times), figsize=(max(8.5, 4.6 * len(times) + 1.2), 3.9 * len(arms)),
                             squeeze=False)
    x1_all = np.concatenate([study[a]["traces"][first][seed] for a in arms])
    x2_all = np.concatenate([study[a]["traces"][o2][seed] for a in arms])
    hi1 = max(1.0, float(np.percentile(x1_all, 99.5)) * 1.1)
    hi2 = max(2.0, float(np.percentile(x2_all, 99.5)) * 1.1)
    g1, g2 = np.meshgrid(np.linspace(0, hi1, 160), np.linspace(0, hi2, 120))
    acts = agent.actions_g_m3
    cmap = plt.matplotlib.colors.ListedColormap(["#9ecae1", "#fdd49e", "#fc9272"][:len(acts)])
    rng = np.random.default_rng(0)
    start = 0.0
    for j, t in enumerate(times):
        a, b = int(round(start * STEPS_PER_DAY)), int(round(t * STEPS_PER_DAY))
        for i, arm in enumerate(arms):
            ax = axes[i, j]
            w = study[arm]["snapshots"][seed][f"{t:g}"]["weights_EUR"]
            ax.pcolormesh(g1, g2, greedy_map(w, agent, g1, g2), cmap=cmap, vmin=-0.5, vmax=len(acts) - 0.5,
                          shading="auto")
            x1, x2 = study[arm]["traces"][first][seed, a:b], study[arm]["traces"][o2][seed, a:b]
            k = rng.choice(x1.size, size=min(3000, x1.size), replace=False)
            ax.plot(x1[k], x2[k], ".", ms=1.2, color="black", alpha=0.35)
            ax.set_xlim(0, hi1)
            ax.set_ylim(0, hi2)
            noon = ", at noon" if agent.hour_of_day else ""
            ax.set_title(f"{label_of(arm)}: greedy policy at day {t:g}{noon}\n(dots: states of days {start:g}-{t:g})",
                         fontsize=9)
            if i == len(arms) - 1:
                ax.set_xlabel(f"{first} [g N/m3]")
            if j == 0:
                ax.set_ylabel(f"{o2} [g O2/m3]")
        start = t
    handles = [plt.matplotlib.patches.Patch(color=cmap(k), label=f"DO set-point {sp:.2f} g/m3")
               for k, sp in enumerate(acts)]
    fig.legend(handles=handles, loc="lower center", ncol=len(acts), fontsize=9, frameon=False)
    fig.suptitle(f"What the agents learned: greedy action over the agent's state (seed {seed})", fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    return fig


FIGURES = {"instruction_time_weather": figure_weather,
           "instruction_time_moving_average": figure_moving_average,
           "instruction_time_weather_change": figure_weather_change,
           "instruction_time_cumulative_saving": figure_cumulative_saving,
           "instruction_time_policy": figure_policy}
