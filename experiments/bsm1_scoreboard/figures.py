"""The scoreboard's figures, from its collected data (``analysis.collect``) only: EQI against OCI per
weather with the Pareto front marked, and the S_NH and N_tot violation times as bars."""
from __future__ import annotations

import numpy as np
from matplotlib.ticker import MaxNLocator

from plant.bsm1.parameters import EvaluationParameters

from ..core.pages import A4_LANDSCAPE_IN, plt


def _days(data: dict) -> str:
    d0, d1 = data["evaluated_days"]
    return f"days {d0:g}-{d1:g}"


def _ok(data: dict, w: str) -> dict:
    return {n: x for n, x in data["weathers"][w]["rows"].items() if x["status"] == "ok"}


def pareto_figure(data: dict):
    weathers = list(data["weathers"])
    fig, axes = plt.subplots(1, len(weathers), figsize=A4_LANDSCAPE_IN, squeeze=False)
    for ax, w in zip(axes[0], weathers, strict=True):
        rows = _ok(data, w)
        front = sorted((x["values"]["OCI"], x["values"]["EQI_kgPU_d"]) for x in rows.values() if x["pareto"])
        if front:
            ax.plot([p[0] for p in front], [p[1] for p in front], color="tab:red", lw=1, ls="--", zorder=1,
                    label="Pareto front")
        for _n, x in rows.items():
            v = x["values"]
            ax.scatter(v["OCI"], v["EQI_kgPU_d"], s=60 if x["pareto"] else 25, zorder=2,
                       color="tab:red" if x["pareto"] else "tab:blue", marker="*" if x["pareto"] else "o")
            ax.annotate(x["label"], (v["OCI"], v["EQI_kgPU_d"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set(xlabel=f"OCI [-] ({_days(data)})", ylabel=f"EQI [kg PU/d] ({_days(data)})", title=f"{w} weather")
        ax.xaxis.set_major_locator(MaxNLocator(3))  # OCI has five digits: few ticks, so that they stay legible
        ax.tick_params(axis="x", labelrotation=30)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("EQI against OCI; red stars: the rows no other row beats on both (lower is better)")
    fig.tight_layout()
    return fig


def violation_figure(data: dict):
    weathers = list(data["weathers"])
    fig, axes = plt.subplots(2, 1, figsize=A4_LANDSCAPE_IN, sharex=True)
    names = list(data["weathers"][weathers[0]]["rows"])
    labels = [data["weathers"][weathers[0]]["rows"][n]["label"] for n in names]
    pos = np.arange(len(names))
    width = 0.8 / len(weathers)
    limits = dict(EvaluationParameters().limits_g_m3)
    for ax, key, title in ((axes[0], "violation_S_NH_percent_of_time", f"S_NH above {limits['S_NH']:g} g N/m3"),
                           (axes[1], "violation_N_tot_percent_of_time", f"N_tot above {limits['N_tot']:g} g N/m3")):
        for j, w in enumerate(weathers):
            rows = data["weathers"][w]["rows"]
            vals = [rows[n]["values"][key] if rows[n]["status"] == "ok" else np.nan for n in names]
            ax.bar(pos + (j - (len(weathers) - 1) / 2) * width, vals, width, label=w)
            for p, _v, n in zip(pos, vals, names, strict=True):
                if rows[n]["status"] != "ok":
                    ax.text(p + (j - (len(weathers) - 1) / 2) * width, 0, "failed", rotation=90, fontsize=7,
                            ha="center", va="bottom", color="tab:red")
        ax.set(ylabel="violation [% of time]", title=f"Effluent {title}, {_days(data)} of each weather file")
        ax.legend(fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[1].set_xticks(pos, labels, rotation=20, ha="right", fontsize=8)
    fig.tight_layout()
    return fig


def energy_violation_figure(data: dict, default_row: str, published_percent: float, published_label: str):
    """AE + PE [kWh/d] against the S_NH and N_tot violation time [% of time] per weather: every row, and
    the published agent's saving (``published_percent`` of the default's AE + PE [%]) read at the
    default's violation time, where it kept the effluent as the default did."""
    weathers = list(data["weathers"])
    fig, axes = plt.subplots(1, len(weathers), figsize=A4_LANDSCAPE_IN, squeeze=False)
    star = None
    for ax, w in zip(axes[0], weathers, strict=True):
        rows = _ok(data, w)
        points = []
        for name, x in rows.items():
            v = x["values"]
            t = v["violation_S_NH_percent_of_time"] + v["violation_N_tot_percent_of_time"]
            e = v["AE_kWh_d"] + v["PE_kWh_d"]
            ax.scatter(t, e, s=40 if name == default_row else 22, zorder=2,
                       color="black" if name == default_row else "tab:blue")
            points.append((e, t, x["label"]))
        ts_ = [t for _e, t, _l in points]
        mid = (min(ts_) + max(ts_)) / 2 if ts_ else 0.0  # labels of the right half to the left of their point
        for k, (e, t, label) in enumerate(sorted(points)):  # neighbours' labels above and below, inside the box
            ax.annotate(label, (t, e), fontsize=6.5, xytext=(-4 if t > mid else 4, 3 if k % 2 else -9),
                        ha="right" if t > mid else "left", textcoords="offset points").set_in_layout(False)
        if default_row in rows:
            v = rows[default_row]["values"]
            t = v["violation_S_NH_percent_of_time"] + v["violation_N_tot_percent_of_time"]
            e = (v["AE_kWh_d"] + v["PE_kWh_d"]) * (1 + published_percent / 100)
            star = ax.scatter(t, e, marker="*", s=120, color="tab:red", zorder=3)
        ax.margins(x=0.35, y=0.08)
        ax.set(xlabel="S_NH + N_tot violation [% of time]", ylabel="AE + PE [kWh/d]", title=f"{w} weather")
        ax.grid(alpha=0.3)
    fig.suptitle(f"Aeration and pumping energy against effluent violation time, {_days(data)} of each weather "
                 "file (lower left is better)")
    if star is not None:
        fig.legend([star], [f"{published_label}: {published_percent:+.1f} % of the default's AE + PE, read at the "
                            "default's violation time"], loc="upper center", bbox_to_anchor=(0.5, 0.94), fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    return fig


__all__ = ["pareto_figure", "violation_figure", "energy_violation_figure"]
