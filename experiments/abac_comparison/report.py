"""The comparison as a table."""
from __future__ import annotations


def table(result: dict) -> str:
    """The comparison as a plain-text table."""
    lines = [f"{'plant':8} {'weather':7} {'controller':10} {'EQI kgPU/d':>11} {'OCI':>9} {'AE kWh/d':>9} "
             f"{'S_NH viol %':>11}"]
    for plant, by_weather in result.items():
        if plant == "tuning":
            continue
        for w, rows in by_weather.items():
            for name, r in rows.items():
                lines.append(f"{plant:8} {w:7} {name:10} {r['EQI_kgPU_d']:11.1f} {r['OCI']:9.1f} {r['AE_kWh_d']:9.1f} "
                             f"{r['S_NH_violation_percent']:11.2f}")
    return "\n".join(lines)


__all__ = ["table"]
