"""The Takacs double-exponential secondary settler (Takacs et al. 1991) as the BSM1 description writes it
(Alex et al. 2008, eqs 39-46; the official settler1d.c): layers of TSS and of the 7 solubles, the
flux limited in the clarification zone only where the layer below is above the threshold, and the
particulate fractions of both outflows those of the settler's feed."""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from plant.infrastructure.checks import check_fields
from plant.units.components import N_COMP, PARTICULATE_IDX, SOLUBLE_IDX, SOLUBLES


@dataclass(frozen=True)
class SettlerParameters:
    """Takacs double-exponential secondary settler (BSM1 description, Table 4).

    Attributes:
        v0_max: Maximum practical settling velocity [m/d].
        v0: Maximum Vesilind settling velocity [m/d].
        r_h: Hindered-zone parameter [m3/g SS].
        r_p: Flocculant-zone parameter [m3/g SS].
        f_ns: Non-settleable fraction [-].
        X_t: Threshold concentration [g SS/m3].
        area_m2: Surface area [m2].
        height_m: Depth [m].
        n_layers: Number of layers [-].
        feed_layer: Feed layer counted from the bottom (1 = bottom) [-].
    """

    v0_max: float = 250.0
    v0: float = 474.0
    r_h: float = 0.000576
    r_p: float = 0.00286
    f_ns: float = 0.00228
    X_t: float = 3000.0
    area_m2: float = 1500.0
    height_m: float = 4.0
    n_layers: int = 10
    feed_layer: int = 6

    def __post_init__(self):
        check_fields(self, positive=("v0_max", "v0", "r_h", "r_p", "X_t", "area_m2", "height_m"),
                      fraction=("f_ns",))
        if not (isinstance(self.n_layers, int) and self.n_layers >= 3):
            raise ValueError(f"SettlerParameters.n_layers must be an integer >= 3, got {self.n_layers!r}")
        if not (isinstance(self.feed_layer, int) and 2 <= self.feed_layer <= self.n_layers - 1):
            raise ValueError(
                f"SettlerParameters.feed_layer must be an integer in [2, n_layers-1] "
                f"(counted from the bottom), got {self.feed_layer!r}")

    @property
    def layer_height_m(self) -> float:
        """Height of one layer, m."""
        return self.height_m / self.n_layers

    @property
    def feed_index_top(self) -> int:
        """0-based index of the feed layer counted from the top (index 0 = top layer)."""
        return self.n_layers - self.feed_layer


def settling_velocity(X, X_min, p: SettlerParameters):
    """Takacs double-exponential settling velocity [m/d] of a layer with TSS X [g SS/m3]."""
    v = p.v0 * (ca.exp(-p.r_h * (X - X_min)) - ca.exp(-p.r_p * (X - X_min)))
    return ca.fmin(p.v0_max, ca.fmax(0, v))


def settler_rhs(X, Z, Q_f, Q_e, Q_u, TSS_f, Z_f, p: SettlerParameters):
    """Time derivatives of the settler layers (index 0 = top).

    X: list of layer TSS [g SS/m3]; Z: list (per layer) of lists of the 7 solubles [g/m3];
    Q_f, Q_e, Q_u: feed, effluent and underflow flows [m3/d]; TSS_f [g SS/m3], Z_f: feed.
    Returns (dX, dZ) with the same layout.
    """
    n, f, h, A = p.n_layers, p.feed_index_top, p.layer_height_m, p.area_m2
    v_up, v_dn = Q_e / A, Q_u / A
    vs = [settling_velocity(X[j], p.f_ns * TSS_f, p) for j in range(n)]
    flux = [vs[j] * X[j] for j in range(n)]
    J = []  # gravity flux from layer j to layer j+1 [g SS/(m2 d)]
    for j in range(n - 1):
        hindered = ca.fmin(flux[j], flux[j + 1])
        if j < f:  # clarification zone: hindering only where the layer below is above X_t
            J.append(ca.if_else(X[j + 1] <= p.X_t, flux[j], hindered))
        else:
            J.append(hindered)
    dX, dZ = [], []
    for j in range(n):
        if j < f:
            up = v_up * (X[j + 1] - X[j])
            dX.append((up + (J[j - 1] if j > 0 else 0) - J[j]) / h)
            dZ.append([v_up * (Z[j + 1][s] - Z[j][s]) / h for s in range(len(SOLUBLES))])
        elif j == f:
            dX.append((Q_f * TSS_f / A + J[j - 1] - J[j] - (v_up + v_dn) * X[j]) / h)
            dZ.append([(Q_f * Z_f[s] / A - (v_up + v_dn) * Z[j][s]) / h for s in range(len(SOLUBLES))])
        else:
            down = v_dn * (X[j - 1] - X[j])
            dX.append((down + J[j - 1] - (J[j] if j < n - 1 else 0)) / h)
            dZ.append([v_dn * (Z[j - 1][s] - Z[j][s]) / h for s in range(len(SOLUBLES))])
    return dX, dZ


def settler_outflow(c5, TSS_f, X_layer, Z_layer):
    """Composition of a settler outflow: solubles of the layer, particulates scaled from tank 5."""
    out = [None] * N_COMP
    ratio = X_layer / (TSS_f + 1e-30)
    for k in PARTICULATE_IDX:
        out[k] = c5[k] * ratio
    for s, k in enumerate(SOLUBLE_IDX):
        out[k] = Z_layer[s]
    return ca.vertcat(*out)


__all__ = ["settling_velocity", "settler_outflow"]
