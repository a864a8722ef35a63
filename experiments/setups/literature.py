"""Published numbers our studies stand beside, each with its source (one place for each)."""
from __future__ import annotations

CROLL_2023_TD3_AE_PE_PERCENT = -14.3
"""TD3 acting on the DO of the aerated tanks and the recycles of BSM1: the change of aeration plus pumping
energy against the BSM1 default control [%] (Croll et al. 2023, Environ. Sci. Technol., doi
10.1021/acs.est.3c00353)."""
CROLL_2023 = "Croll et al. 2023, Environ. Sci. Technol., doi 10.1021/acs.est.3c00353"

__all__ = ["CROLL_2023_TD3_AE_PE_PERCENT", "CROLL_2023"]
