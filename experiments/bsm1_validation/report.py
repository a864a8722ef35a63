"""The validation's tables for the documentation, from the JSON only."""
from __future__ import annotations

from plant.inputs.influent import WEATHERS


def validation_tables(data: dict) -> list:
    """The documentation's tables of the validation JSON: ours against the reference per case."""
    def cell(leaf_, digits=1):
        v, r = leaf_["value"], leaf_["reference"]
        return f"{v:.{digits}f} ({100 * (v / r - 1):+.3f} %)" if r else f"{v:.{digits}f}"

    def viol(case, k):
        v = case["violations"][k]["percent_of_time"]
        return f"{v['value']:.2f} / {v['reference']:.2f}"

    rows = []
    for key, name in (("open_loop_performance", "open loop"), ("closed_loop_performance", "closed loop")):
        for w in WEATHERS:
            c = data[key][w]
            rows.append([f"{name} {w}", cell(c["EQI_kgPU_d"]), cell(c["OCI"]), cell(c["SP_sludge_for_disposal_kg_d"]),
                         cell(c["AE_kWh_d"]), viol(c, "N_tot"), viol(c, "S_NH")])
    tables = [("Ideal sensors: ours (relative error against the official Matlab/Simulink BSM1)",
               ["case", "EQI [kg PU/d]", "OCI [-]", "SP [kg SS/d]", "AE [kWh/d]", "N_tot viol. [% ours / ref]",
                "S_NH viol. [% ours / ref]"], rows)]
    noisy = [[f"closed loop {w}"] + [cell(data["closed_loop_performance"][w]["default_with_sensor_noise"][m], d)
                                     for m, d in (("EQI_kgPU_d", 1), ("OCI", 1), ("SP_sludge_for_disposal_kg_d", 1),
                                                  ("AE_kWh_d", 2), ("PE_kWh_d", 2))]
             for w in WEATHERS if "default_with_sensor_noise" in data["closed_loop_performance"][w]]
    if noisy:
        tables.append(("The BSM1 sensors, KLa5 actuator and the official noise file (default_with_sensor_noise)",
                       ["case", "EQI [kg PU/d]", "OCI [-]", "SP [kg SS/d]", "AE [kWh/d]", "PE [kWh/d]"], noisy))
    return tables


__all__ = ["validation_tables"]
