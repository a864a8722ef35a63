"""What the validation compares and where it reads and writes."""
from __future__ import annotations

from pathlib import Path

from experiments.core.paths import DATA, FIGURES
from plant.inputs.influent import OFFICIAL_DATA_DIR

DATA_JSON = DATA / "bsm1_validation.json"
FIGURE = FIGURES / "bsm1_validation.png"
DEFAULT_REFS = Path(__file__).resolve().parents[1] / "data"  # the shipped copy of the reference numbers
DEFAULT_DATA = OFFICIAL_DATA_DIR
METRICS = ("EQI_kgPU_d", "IQI_kgPU_d", "SP_sludge_for_disposal_kg_d", "AE_kWh_d", "PE_kWh_d",
           "ME_kWh_d", "OCI")
EFFLUENT_KEYS = ("S_NH", "S_NO", "N_tot", "TKN", "COD_tot", "BOD5", "TSS", "Q")
NOISY_METRICS = ("EQI_kgPU_d", "OCI", "SP_sludge_for_disposal_kg_d", "AE_kWh_d", "PE_kWh_d", "ME_kWh_d")


__all__ = ["DATA_JSON", "FIGURE", "DEFAULT_REFS", "DEFAULT_DATA", "METRICS", "EFFLUENT_KEYS", "NOISY_METRICS"]
