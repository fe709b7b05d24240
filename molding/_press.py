"""Scalar kernel of the virtual press (the physics of :mod:`molding.machine`).

Plain scalar functions on a state vector, compiled by numba when available
(:mod:`molding._jit`) and otherwise run as Python. :class:`molding.machine.
InjectionMoldingMachine` and the batch engine (:mod:`molding.batch`) both
call them, so the physics exists once. Like the press, this module imports
no algorithm of the package.

Vectors
-------
state ``s`` (float64, length :data:`N_STATE`), indices ``XV`` .. ``PFREEZE``;
per-cycle constants ``c`` (``AT`` WLF shift, ``SKIN`` undercooling factor,
``CRING`` check-ring conductance); parameters ``prm`` in the order of
:data:`FIELDS` (values of :class:`molding.machine.MachineParams`).
"""

from __future__ import annotations

import math

from ._jit import njit

#: MachineParams fields used by the kernel, in the order of the ``prm`` vector.
FIELDS = (
    "supply_pressure",
    "area_ratio",
    "valve_flow_coefficient",
    "valve_time_constant",
    "orifice_transition",
    "leakage_conductance",
    "oil_volume",
    "oil_bulk_modulus",
    "melt_density",
    "melt_bulk_modulus",
    "runner_volume",
    "cavity_length",
    "cavity_width",
    "cavity_thickness",
    "delivery_resistance",
    "delivery_stress",
    "gate_share",
    "runner_front_resistance",
    "cavity_front_resistance",
    "front_stress",
    "power_law_index",
    "gate_thickness",
    "gate_skin_rate",
    "gate_skin_erosion",
    "cavity_skin_rate",
    "cooling_time_constant",
)
(
    SUPPLY,
    RATIO,
    CV,
    TAU_V,
    D0,
    C_LEAK,
    V_OIL,
    BETA_OIL,
    RHO,
    BETA,
    V_RUNNER,
    LENGTH,
    WIDTH,
    THICK,
    R_DELIVERY,
    S_DELIVERY,
    GATE_SHARE,
    R_RUNNER_FRONT,
    R_CAVITY_FRONT,
    S_FRONT,
    N_POWER,
    GATE_H,
    KAPPA_G,
    EROSION,
    KAPPA_C,
    TAU_COOL,
) = range(len(FIELDS))

#: State vector layout.
XV, PH, VF, MC, MB, MRING, P, SG, TCAV, T, PHASE, TFREEZE, PFREEZE = range(13)
N_STATE = 13
#: Per-cycle constants layout.
AT, SKIN, CRING = range(3)
N_CONST = 3
#: Phase codes (``PHASES`` of :mod:`molding.machine` in this order).
RUNNER, FILLING, PACKING, HOLDING = 0.0, 1.0, 2.0, 3.0


@njit
def ellis(dp, r0, pstar, m):
    """Ellis law ``Q = dp/r0 (1 + (|dp|/P*)^m)`` and ``dQ/d(dp)`` (m = 1/n - 1)."""
    a = abs(dp) / pstar
    s = a**m
    q = dp / r0 * (1.0 + s)
    dq = (1.0 + (m + 1.0) * s) / r0
    return q, dq


@njit
def valve_flow(s, prm, ph):
    """Orifice flow of the supply servo-valve and its derivative in ``p_h``."""
    d = prm[SUPPLY] - ph
    c = prm[CV] * s[XV]
    d0 = prm[D0]
    if d > d0:
        sq = math.sqrt(d)
        return c * sq, -c / (2.0 * sq)
    # laminar near zero drop (continuous value and slope at d0 up to a factor)
    k = c / math.sqrt(d0)
    return k * d, -k


@njit
def ring(s, c, prm, h, ph):
    """Check-ring back-leakage: move melt from the screw chamber back (g)."""
    dm = min(prm[RHO] * c[CRING] * prm[RATIO] * ph * h, s[MB])
    s[MB] -= dm
    s[MRING] += dm


@njit
def update_phase(s, prm):
    vr = prm[V_RUNNER]
    if s[PHASE] == RUNNER and s[VF] >= vr:
        s[PHASE] = FILLING
    if s[PHASE] == FILLING and s[VF] >= vr + prm[LENGTH] * prm[WIDTH] * prm[THICK]:
        s[PHASE] = PACKING
    if s[PHASE] == PACKING and 2.0 * math.sqrt(s[SG]) >= 0.999 * prm[GATE_H]:
        s[PHASE] = HOLDING
        s[TFREEZE] = s[T]
        s[PFREEZE] = s[P]


@njit
def substep(s, c, prm, u, h):
    """Advance the state by ``h`` seconds at the valve opening ``u`` (%)."""
    r = prm[RATIO]
    # valve spool: exact first-order lag toward u/100
    s[XV] = u / 100.0 + (s[XV] - u / 100.0) * math.exp(-h / prm[TAU_V])
    ph, p = s[PH], s[P]
    beta = prm[BETA]
    m = 1.0 / prm[N_POWER] - 1.0
    rho = prm[RHO]
    sealed = s[PHASE] == HOLDING
    # lumped capacitance of the hydraulic node, in p_h units (cm^3/MPa)
    v_b = s[MB] / (rho * (1.0 + r * ph / beta))
    c_h = prm[V_OIL] / prm[BETA_OIL] + r * r * v_b / beta
    qv, dqv = valve_flow(s, prm, ph)
    c_leak = prm[C_LEAK] + r * r * c[CRING]
    f1 = qv - c_leak * ph
    j11 = dqv - c_leak
    if sealed:
        # gate frozen: only the hydraulics move; exact step of the linearised node
        lam = j11 / c_h
        s[PH] = ph + f1 / c_h * (math.expm1(lam * h) / lam if lam != 0 else h)
        s[PH] = min(max(s[PH], 0.0), prm[SUPPLY])
        ring(s, c, prm, h, s[PH])
        s[T] += h
        s[P] = s[PFREEZE] * math.exp(-(s[T] - s[TFREEZE]) / prm[TAU_COOL])
        return
    # delivery path nozzle -> gate with the gate skin
    hg = prm[GATE_H]
    delta_g = math.sqrt(s[SG])
    open_frac = max(1.0 - 2.0 * delta_g / hg, 1e-3)
    r_in = prm[R_DELIVERY] * c[AT] * (1.0 - prm[GATE_SHARE] + prm[GATE_SHARE] / open_frac**3)
    qi, dqi = ellis(r * ph - p, r_in, prm[S_DELIVERY], m)
    # advancing front
    cavity_volume = prm[LENGTH] * prm[WIDTH] * prm[THICK]
    full_volume = prm[V_RUNNER] + cavity_volume
    filling = s[VF] < full_volume
    if filling:
        vr = prm[V_RUNNER]
        skin = math.sqrt(2.0 * prm[KAPPA_C] * c[SKIN] * s[TCAV])
        gap = max(1.0 - 2.0 * skin / prm[THICK], 0.05)
        r_front = c[AT] * (
            prm[R_RUNNER_FRONT] * min(s[VF], vr) / vr
            + prm[R_CAVITY_FRONT] * max(s[VF] - vr, 0.0) / cavity_volume / gap**3
        )
        qf, dqf = ellis(p, max(r_front, 1e-6), prm[S_FRONT], m)
        if not qf > 0:
            dqf = 0.0
        qf = max(qf, 0.0)
    else:
        qf = dqf = 0.0
    c_n = s[VF] / beta
    g = 1.0 + p / beta
    # linearly implicit Euler on (p_h, p)
    f1 -= r * qi
    j11 -= r * r * dqi
    j12 = r * dqi
    f2 = qi - qf * g
    j21 = r * dqi
    j22 = -dqi - dqf * g - qf / beta
    a11 = c_h - h * j11
    a12 = -h * j12
    a21 = -h * j21
    a22 = c_n - h * j22
    det = a11 * a22 - a12 * a21
    d1 = h * (f1 * a22 - a12 * f2) / det
    d2 = h * (a11 * f2 - a21 * f1) / det
    ph_new = min(max(ph + d1, 0.0), prm[SUPPLY])
    # the linearised fluxes of the same step move mass and volume
    qi = qi + dqi * (r * d1 - d2)
    dm = min(rho * qi * h, s[MB])  # cannot deliver more melt than the barrel holds
    dm = max(dm, -s[MC])
    s[MB] -= dm
    s[MC] += dm
    if filling:
        qf_new = max(qf + dqf * d2, 0.0)
        s[VF] = min(s[VF] + qf_new * h, full_volume, s[MC] / rho)
    ring(s, c, prm, h, ph_new)
    s[PH] = ph_new
    # pressure from the equation of state of the node (mass-consistent)
    s[P] = max(beta * (s[MC] / (rho * s[VF]) - 1.0), 0.0)
    # skins
    if s[VF] > prm[V_RUNNER]:
        s[TCAV] += h
        kap = prm[KAPPA_G] * c[SKIN]
        rate = 2.0 * prm[EROSION] * abs(qi)
        if rate > 1e-12:
            s_eq = 2.0 * kap / rate
            s[SG] = s_eq + (s[SG] - s_eq) * math.exp(-rate * h)
        else:
            s[SG] += 2.0 * kap * h
    s[T] += h
    update_phase(s, prm)


@njit
def step(s, c, prm, u, dt, n_sub):
    """Hold the opening ``u`` (%) for one interval ``dt`` (``n_sub`` substeps).

    After gate freeze-off (holding) the sealed cavity is analytic and the
    hydraulic node is advanced by one exponential step of the whole interval.
    """
    if s[PHASE] == HOLDING:
        substep(s, c, prm, u, dt)
        return
    h = dt / n_sub
    for _ in range(n_sub):
        substep(s, c, prm, u, h)


@njit
def sensor(p, sd, q, draw):
    """Transducer reading: ``p + sd * draw``, quantised to ``q`` (if > 0), >= 0 (MPa)."""
    y = p + sd * draw
    if q > 0:
        y = q * round(y / q)
    return max(y, 0.0)
