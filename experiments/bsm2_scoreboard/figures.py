"""The BSM2 scoreboard's figures, from the collected data and the stored runs only: EQI against OCI per
row, and two weeks of the closed-loop rows' DO set-point and tank-5 NH4."""
from __future__ import annotations

from ..core.pages import A4_LANDSCAPE_IN, plt

TRACE_DAYS = (300.0, 314.0)
"""The two weeks the trace figure shows [d] (in the evaluation window)."""


def index_figure(data: dict):
    fig, ax = plt.subplots(figsize=A4_LANDSCAPE_IN)
    for k, (name, row) in enumerate(data["rows"].items()):
        v = row["values"]
        ax.scatter(v["OCI_SP_flow_only"], v["EQI_kgPU_d"], s=50, color="black" if name == "default" else "tab:blue")
        ax.annotate(row["label"], (v["OCI_SP_flow_only"], v["EQI_kgPU_d"]), fontsize=8,
                    xytext=(4, 4 + 10 * (k % 2)), textcoords="offset points")  # rows that nearly coincide stay legible
        pub = row.get("published")
        if pub:
            ax.scatter(pub["OCI_SP_flow_only"], pub["EQI_kgPU_d"], marker="x", s=60, color="tab:red")
            ax.annotate(f"MATLAB ({row['label']})", (pub["OCI_SP_flow_only"], pub["EQI_kgPU_d"]), fontsize=7,
                        color="tab:red", xytext=(4, -10), textcoords="offset points")
    d0, d1 = data["t_start_d"], data["days"]
    ax.set(xlabel=f"OCI [-] (days {d0:g}-{d1:g}; sludge as its disposal flow)",
           ylabel=f"EQI [kg PU/d] (days {d0:g}-{d1:g})",
           title="BSM2: effluent quality against operational cost (lower left is better; x: the ring test's MATLAB)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def trace_figure(traces: dict):
    """``traces``: {label: (t_d, DO set-point [g O2/m3], tank-5 NH4 [g N/m3])} over ``TRACE_DAYS``."""
    fig, axes = plt.subplots(2, 1, figsize=A4_LANDSCAPE_IN, sharex=True)
    for label, (t, sp, nh) in traces.items():
        axes[0].plot(t, sp, lw=0.8, label=label)
        axes[1].plot(t, nh, lw=0.8, label=label)
    axes[0].set(ylabel="DO set-point of tank 4 [g O2/m3]", title=f"Days {TRACE_DAYS[0]:g}-{TRACE_DAYS[1]:g}")
    axes[1].set(ylabel="tank-5 NH4 [g N/m3]", xlabel="time [d]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


def window(samples, t0: float, t1: float) -> tuple:
    t = samples.t_d
    w = (t >= t0) & (t <= t1)
    return t[w], samples.column("DO_setpoint_g_m3")[w], samples.column("S_NH5_g_m3")[w]


__all__ = ["index_figure", "trace_figure", "window", "TRACE_DAYS"]
