"""The ASM1 kinetics (Henze et al. 1987) as the BSM1 description writes them (Alex et al. 2008, eqs 1-21):
the parameters at 15 degC, the eight process rates and the stoichiometric matrix, for CasADi expressions.

As in the official implementation (asm1.c), the rates are evaluated on concentrations clipped at zero.
The temperature laws that move the rates (BSM2) are ``plant.units.temperature``'s.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from plant.infrastructure.checks import check_fields
from plant.units.components import IDX, N_COMP


@dataclass(frozen=True)
class ASM1Parameters:
    """ASM1 stoichiometric and kinetic parameters at 15 degC (BSM1 description, Tables 2-3).

    Attributes:
        Y_A: Autotrophic yield [g COD/g N].
        Y_H: Heterotrophic yield [g COD/g COD].
        f_P: Fraction of biomass to particulate products [-].
        i_XB: Nitrogen in biomass [g N/g COD].
        i_XP: Nitrogen in particulate products [g N/g COD].
        mu_H: Maximum heterotrophic growth rate [1/d].
        K_S: Half-saturation of readily biodegradable substrate [g COD/m3].
        K_OH: Oxygen half-saturation of the heterotrophs [g O2/m3].
        K_NO: Nitrate half-saturation [g N/m3].
        b_H: Heterotrophic decay [1/d].
        eta_g: Anoxic growth correction [-].
        eta_h: Anoxic hydrolysis correction [-].
        k_h: Maximum hydrolysis rate [g COD/(g COD d)].
        K_X: Hydrolysis half-saturation [g COD/g COD].
        mu_A: Maximum autotrophic growth rate [1/d].
        K_NH: Ammonium half-saturation of the autotrophs [g N/m3].
        b_A: Autotrophic decay [1/d].
        K_OA: Oxygen half-saturation of the autotrophs [g O2/m3].
        k_a: Ammonification rate [m3/(g COD d)].
    """

    Y_A: float = 0.24
    Y_H: float = 0.67
    f_P: float = 0.08
    i_XB: float = 0.08
    i_XP: float = 0.06
    mu_H: float = 4.0
    K_S: float = 10.0
    K_OH: float = 0.2
    K_NO: float = 0.5
    b_H: float = 0.3
    eta_g: float = 0.8
    eta_h: float = 0.8
    k_h: float = 3.0
    K_X: float = 0.1
    mu_A: float = 0.5
    K_NH: float = 1.0
    b_A: float = 0.05
    K_OA: float = 0.4
    k_a: float = 0.05

    def __post_init__(self):
        check_fields(
            self,
            positive=("Y_A", "Y_H", "mu_H", "K_S", "K_OH", "K_NO", "k_h", "K_X", "mu_A",
                      "K_NH", "K_OA"),
            nonnegative=("i_XB", "i_XP", "b_H", "b_A", "k_a"),
            fraction=("f_P", "eta_g", "eta_h"),
        )
        if self.Y_H >= 1:
            raise ValueError(f"ASM1Parameters.Y_H must be < 1 g COD/g COD, got {self.Y_H!r}")


N_PROCESSES = 8


def asm1_process_rates(c, p: ASM1Parameters):
    """The 8 ASM1 process rates rho_1..rho_8 [g/(m3 d)] (BSM1 description eqs 1-8).

    As in the official implementation, the rates are evaluated on concentrations clipped at 0.
    """
    z = [ca.fmax(c[i], 0) for i in range(N_COMP)]
    S_S, X_S, X_BH, X_BA = z[IDX["S_S"]], z[IDX["X_S"]], z[IDX["X_BH"]], z[IDX["X_BA"]]
    S_O, S_NO, S_NH, S_ND, X_ND = (z[IDX[n]] for n in ("S_O", "S_NO", "S_NH", "S_ND", "X_ND"))
    monod_S = S_S / (p.K_S + S_S)
    sw_O = S_O / (p.K_OH + S_O)
    sw_anox = p.K_OH / (p.K_OH + S_O) * S_NO / (p.K_NO + S_NO)
    rho1 = p.mu_H * monod_S * sw_O * X_BH
    rho2 = p.mu_H * monod_S * sw_anox * p.eta_g * X_BH
    rho3 = p.mu_A * S_NH / (p.K_NH + S_NH) * S_O / (p.K_OA + S_O) * X_BA
    rho4 = p.b_H * X_BH
    rho5 = p.b_A * X_BA
    rho6 = p.k_a * S_ND * X_BH
    # X_S/X_BH / (K_X + X_S/X_BH) * X_BH written without dividing by a vanishing X_BH
    hydrolysis = p.k_h * X_S / (p.K_X * X_BH + X_S + 1e-30) * X_BH
    rho7 = hydrolysis * (sw_O + p.eta_h * sw_anox)
    rho8 = rho7 * X_ND / (X_S + 1e-30)
    return ca.vertcat(rho1, rho2, rho3, rho4, rho5, rho6, rho7, rho8)


def asm1_stoichiometry(p: ASM1Parameters) -> ca.DM:
    """Stoichiometric matrix nu [13 components x 8 processes]: r = nu @ rho (eqs 9-21)."""
    nu = ca.DM.zeros(N_COMP, N_PROCESSES)
    i = IDX
    Y_H, Y_A, f_P, i_XB, i_XP = p.Y_H, p.Y_A, p.f_P, p.i_XB, p.i_XP
    nu[i["S_S"], 0] = nu[i["S_S"], 1] = -1 / Y_H
    nu[i["S_S"], 6] = 1
    nu[i["X_S"], 3] = nu[i["X_S"], 4] = 1 - f_P
    nu[i["X_S"], 6] = -1
    nu[i["X_BH"], 0] = nu[i["X_BH"], 1] = 1
    nu[i["X_BH"], 3] = -1
    nu[i["X_BA"], 2] = 1
    nu[i["X_BA"], 4] = -1
    nu[i["X_P"], 3] = nu[i["X_P"], 4] = f_P
    nu[i["S_O"], 0] = -(1 - Y_H) / Y_H
    nu[i["S_O"], 2] = -(4.57 - Y_A) / Y_A
    nu[i["S_NO"], 1] = -(1 - Y_H) / (2.86 * Y_H)
    nu[i["S_NO"], 2] = 1 / Y_A
    nu[i["S_NH"], 0] = nu[i["S_NH"], 1] = -i_XB
    nu[i["S_NH"], 2] = -(i_XB + 1 / Y_A)
    nu[i["S_NH"], 5] = 1
    nu[i["S_ND"], 5] = -1
    nu[i["S_ND"], 7] = 1
    nu[i["X_ND"], 3] = nu[i["X_ND"], 4] = i_XB - f_P * i_XP
    nu[i["X_ND"], 7] = -1
    nu[i["S_ALK"], 0] = -i_XB / 14
    nu[i["S_ALK"], 1] = (1 - Y_H) / (14 * 2.86 * Y_H) - i_XB / 14
    nu[i["S_ALK"], 2] = -(i_XB / 14 + 1 / (7 * Y_A))
    nu[i["S_ALK"], 5] = 1 / 14
    return nu


__all__ = ["asm1_process_rates", "asm1_stoichiometry"]
