"""Scalar kernel of the virtual press (the physics of :mod:`molding.press.machine`).

Plain scalar functions on a state vector, compiled by numba when available
(:mod:`molding.utils.jit`) and otherwise run as Python.
:class:`~molding.press.machine.InjectionMoldingMachine` and the batch engine
(:mod:`molding.experiments.batch`) both call them, so the physics exists once. Like the press, this module imports
no algorithm of the package.

Integrators
-----------
:func:`step` advances one sampling interval with the method of
:data:`TRBDF2` (default: :func:`trbdf2_interval`, error-controlled TR-BDF2
steps, phase events located inside the step) or :data:`EULER` (fixed
:func:`substep` s, the first-order linearly implicit Euler of the press before
TR-BDF2, kept as the reference of :mod:`molding.studies.accuracy`). Both integrate
the same right-hand side; :func:`rates` writes it in mass coordinates for
TR-BDF2, :func:`substep` in pressure coordinates for the Euler step.

Vectors
-------
state ``s`` (float64, length :data:`N_STATE`), indices ``XV`` .. ``PFREEZE``
(and ``XV_RATE``, ``ARRIVE`` of the structural variants),
``H`` (the next TR-BDF2 step proposed, s; 0 at injection start) and the
integrator's memory ``F_PH`` .. ``RATE`` (the rates at the state from the last
step, first same as last, and its Newton contraction rate; 0 at injection
start), so that a step is a function of the state alone;
per-cycle constants ``c`` (``AT`` WLF shift, ``SKIN`` undercooling factor,
``CRING`` check-ring conductance); parameters ``prm`` in the order of
:data:`FIELDS` (values of :class:`molding.press.machine.MachineParams`).
"""

from __future__ import annotations

import math

from molding.utils.jit import njit, pointer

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
    "tolerance",
    "pump_flow",
    "line_conductance",
    "viscosity",
    "fill",
    "valve",
    "valve_frequency",
    "valve_damping",
    "valve_rate_limit",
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
    TOL,
    Q_PUMP,
    C_LINE,
    VISCOSITY,
    FILL,
    VALVE,
    F_VALVE,
    ZETA_VALVE,
    RATE_VALVE,
) = range(len(FIELDS))
#: The press's structural variants: ``{field: choices}``, the reference structure first; the
#: kernel reads a choice as its index in the tuple (:data:`ELLIS`, :data:`CROSS`, ...).
STRUCTURES = {
    "viscosity": ("ellis", "cross_wlf"),
    "fill": ("lumped", "flow_length"),
    "valve": ("first_order", "second_order"),
}
ELLIS, CROSS = 0.0, 1.0
LUMPED, FLOW_LENGTH = 0.0, 1.0
FIRST_ORDER, SECOND_ORDER = 0.0, 1.0
#: Sharpness k of the pump's flow limit in :func:`valve_flow` (the relief
#: valve's pressure override: the supply pressure sags gradually, not at a corner).
PUMP_SHARPNESS = 4.0

#: State vector layout. ``F_PH`` .. ``F_RING``: the rates of :func:`rates` at the
#: state (the last TR-BDF2 stage's, first same as last), valid when ``F_OK`` is 1;
#: ``RATE``: the contraction rate of that stage's Newton iteration.
XV, PH, VF, MC, MB, MRING, P, SG, TCAV, T, PHASE, TFREEZE, PFREEZE, H = range(14)
F_PH, F_MC, F_VF, F_SG, F_RING, F_OK, RATE = range(14, 21)
#: ``XV_RATE``: the spool's velocity (1/s) of the second-order valve; ``ARRIVE`` ..
#: ``ARRIVE + N_SEGMENTS - 1``: the cavity time (``TCAV``, s) at which the front of the
#: flow-length fill passed the end of each of the cavity's :data:`N_SEGMENTS` equal segments.
XV_RATE, ARRIVE = 21, 22
#: Segments of the cavity's flow length in the ``flow_length`` fill (6.3 mm each).
N_SEGMENTS = 16
N_STATE = ARRIVE + N_SEGMENTS
#: Per-cycle constants layout.
AT, SKIN, CRING = range(3)
N_CONST = 3
#: Phase codes (``PHASES`` of :mod:`molding.press.machine` in this order).
RUNNER, FILLING, PACKING, HOLDING = 0.0, 1.0, 2.0, 3.0


@njit(inline="always")
def ellis(dp, r0, pstar, m):
    """Ellis law ``Q = dp/r0 (1 + (|dp|/P*)^m)`` and ``dQ/d(dp)`` (m = 1/n - 1)."""
    a = abs(dp) / pstar
    s = math.exp(m * math.log(a)) if a > 0.0 else a**m  # a^m, faster than pow
    g = 1.0 / r0
    return dp * g * (1.0 + s), (1.0 + (m + 1.0) * s) * g


#: Newton iterations (at most) of the Cross law's inversion in :func:`cross` and their
#: convergence test on ``log x``.
CROSS_ITERATIONS, CROSS_TOL = 30, 1e-13


@njit(inline="always")
def cross(dp, r0, pstar, n):
    """Cross law of a channel: the flow ``Q`` at the pressure drop ``dp`` and ``dQ/d(dp)``.

    The Cross viscosity ``eta = eta0 / (1 + (eta0 gamma / tau*)^(1 - n))`` (Cross 1965; the
    shear-rate law of Cross-WLF) written for a channel of zero-shear resistance ``r0`` and
    transition pressure drop ``P*`` (the drop at the wall stress ``tau*``) is
    ``dp = r0 Q / (1 + (r0 |Q| / P*)^(1 - n))``: Newtonian at small flows and a power law
    of index ``n`` at large ones, like :func:`ellis`, whose law is written in the stress
    (``Q`` explicit) where the Cross law is written in the rate (``dp`` explicit). Solved
    for ``x = r0 |Q| / P*`` by Newton's method on ``log x - log(1 + x^(1-n)) = log(|dp|/P*)``
    (increasing with a slope of at least ``n`` and concave, so every iterate after the
    first approaches the root from below).
    """
    a = abs(dp) / pstar
    g = 1.0 / r0
    if a <= 0.0:
        return 0.0, g
    e = 1.0 - n
    la = math.log(a)
    y = la if la < 0.0 else la / n  # the Newtonian or the power-law asymptote
    for _ in range(CROSS_ITERATIONS):
        w = math.exp(e * y)
        f = y - math.log1p(w) - la
        slope = 1.0 - e * w / (1.0 + w)
        step = f / slope
        y -= step
        if abs(step) < CROSS_TOL:
            break
    x = math.exp(y)
    w = math.exp(e * y)
    slope = 1.0 - e * w / (1.0 + w)
    q = pstar * x * g
    return (q if dp > 0.0 else -q), x / (a * slope) * g


@njit(inline="always")
def melt_flow(prm, dp, r0, pstar, m):
    """Melt flow of a channel by the press's viscosity law (:data:`VISCOSITY`): :func:`ellis`
    (``m = 1/n - 1``) or :func:`cross`. Returns ``Q`` (cm^3/s) and ``dQ/d(dp)``."""
    if prm[VISCOSITY] == CROSS:
        return cross(dp, r0, pstar, prm[N_POWER])
    return ellis(dp, r0, pstar, m)


@njit(inline="always")
def skin_gap(prm, c, age):
    """Open fraction of the cavity's thickness after ``age`` s of skin growth (>= 0.05)."""
    skin = math.sqrt(2.0 * prm[KAPPA_C] * c[SKIN] * max(age, 0.0))
    return max(1.0 - 2.0 * skin / prm[THICK], 0.05)


@njit
def flow_length_integral(s, c, prm, vf, tcav):
    """``integral dV / gap(V)^3`` over the filled cavity (cm^3) of the flow-length fill.

    The front advances along the cavity's length; the melt at a distance from the gate
    arrived there when the front passed it, so its frozen skin is as old as that (the
    lumped fill gives the whole filled length the skin of the oldest melt). The cavity is
    cut into :data:`N_SEGMENTS` equal segments; a segment's skin is that of its mid-point
    (arrival midway between its ends' arrival times ``ARRIVE``, the gate's at 0), the front's
    partial segment's that of half its age; an end the committed state's front has not yet
    passed is taken as reached now (``tcav``, within a step). The front's own channel is
    open (gap 1), so the integral grows by ``dV_f`` at the front.
    """
    vcav = prm[LENGTH] * prm[WIDTH] * prm[THICK]
    dv = vcav / N_SEGMENTS
    vr = prm[V_RUNNER]
    filled = min(max(vf - vr, 0.0), vcav)
    total = 0.0
    before = 0.0
    j = 0
    while j < N_SEGMENTS and (j + 1) * dv <= filled:
        after = s[ARRIVE + j] if vr + (j + 1) * dv <= s[VF] else tcav
        g = skin_gap(prm, c, tcav - 0.5 * (before + after))
        total += dv / (g * g * g)
        before = after
        j += 1
    rest = filled - j * dv
    if rest > 0.0:
        g = skin_gap(prm, c, 0.5 * (tcav - before))
        total += rest / (g * g * g)
    return total


@njit
def record_arrivals(s, prm, vf0, t0):
    """Write into ``ARRIVE`` the cavity time at which the front passed each segment end
    between the filled volumes ``vf0`` (at cavity time ``t0``) and ``s[VF]`` (at
    ``s[TCAV]``), by linear interpolation (the flow-length fill's memory)."""
    vcav = prm[LENGTH] * prm[WIDTH] * prm[THICK]
    dv = vcav / N_SEGMENTS
    vr = prm[V_RUNNER]
    vf1 = s[VF]
    if not vf1 > vf0:
        return
    for j in range(N_SEGMENTS):
        end = vr + (j + 1) * dv
        if vf0 < end <= vf1:
            s[ARRIVE + j] = t0 + (s[TCAV] - t0) * (end - vf0) / (vf1 - vf0)


#: Spool integration steps per period of the second-order valve's natural frequency.
SPOOL_STEPS = 40


@njit
def spool(prm, x, v, u, h):
    """Second-order servo-valve spool: ``(x, v)`` after ``h`` s at the command ``u`` (%).

    ``x'' = w^2 (u/100 - x) - 2 zeta w x'`` with ``w = 2 pi valve_frequency`` and
    ``zeta = valve_damping`` (the second-order fit of a valve data sheet's frequency
    response), the spool's speed limited to ``valve_rate_limit`` full strokes per second
    (the slew limit of the pilot stage, the data sheet's step response) and its position to
    the stroke, 0-1. The trapezoidal rule (A-stable, exact for the oscillator's energy) at
    :data:`SPOOL_STEPS` steps per period; a step whose speed would pass the limit is held at
    it from the instant the speed reaches it (linear in the step), so the ramp does not lag
    by half a step.
    """
    w = 2.0 * math.pi * prm[F_VALVE]
    z = prm[ZETA_VALVE]
    vmax = prm[RATE_VALVE]
    uu = u / 100.0
    n = max(1, int(math.ceil(h * prm[F_VALVE] * SPOOL_STEPS - 1e-9)))
    d = h / n
    # (I - d/2 A) y1 = (I + d/2 A) y0 + d b, A = [[0, 1], [-w^2, -2 z w]], b = [0, w^2 uu]
    a11, a12 = 1.0, -0.5 * d
    a21, a22 = 0.5 * d * w * w, 1.0 + d * z * w
    det = a11 * a22 - a12 * a21
    for _ in range(n):
        r1 = x + 0.5 * d * v
        r2 = v + 0.5 * d * (-w * w * x - 2.0 * z * w * v) + d * w * w * uu
        x1 = (r1 * a22 - a12 * r2) / det
        v1 = (a11 * r2 - a21 * r1) / det
        if abs(v1) > vmax:
            # the speed reaches its limit after the share phi of the step (v linear in it)
            vc = math.copysign(vmax, v1)
            phi = (vc - v) / (v1 - v)
            x1 = x + d * (phi * 0.5 * (v + vc) + (1.0 - phi) * vc)
            v1 = vc
        if x1 < 0.0 or x1 > 1.0:
            x1, v1 = min(max(x1, 0.0), 1.0), 0.0  # at the end of its stroke
        x, v = x1, v1
    return x, v


@njit(inline="always")
def spool_after(s, prm, u, h):
    """The spool ``(x_v, velocity)`` ``h`` s after the state ``s`` at the command ``u`` (%),
    by the press's valve (:data:`VALVE`): the exact first-order lag or :func:`spool`."""
    if prm[VALVE] == SECOND_ORDER:
        return spool(prm, s[XV], s[XV_RATE], u, h)
    return u / 100.0 + (s[XV] - u / 100.0) * math.exp(-h / prm[TAU_V]), 0.0


@njit(inline="always")
def full_volume(prm):
    """Runner plus cavity volume (cm^3): switch-over when the front reaches it."""
    return prm[V_RUNNER] + prm[LENGTH] * prm[WIDTH] * prm[THICK]


@njit(inline="always")
def eos_pressure(s, prm):
    """Gate pressure (MPa) from the node's melt mass and filled volume (>= 0)."""
    return max(prm[BETA] * (s[MC] / (prm[RHO] * s[VF]) - 1.0), 0.0)


@njit(inline="always")
def valve_flow(prm, xv, ph):
    """Flow of the supply servo-valve (cm^3/s) at spool position ``xv`` and
    its derivative in ``p_h``.

    The orifice law ``C sqrt(p_s - p_h)`` from the relief-valve setting
    ``p_s``, where the servo-valve's ``C_v x_v`` is in series with the fixed
    restriction of the supply line ``C_line`` (check valve, manifold, hose:
    ``1/C^2 = 1/(C_v x_v)^2 + 1/C_line^2``), limited by the pump's delivery
    ``Q_pump``: a fixed-displacement
    pump with a relief valve (or a pressure-compensated pump) holds ``p_s``
    while the valve takes less than ``Q_pump`` and sags below it when the
    valve would take more, so the valve passes at most ``Q_pump``. Written
    as the smooth minimum ``q (1 + (|q|/Q_pump)^k)^(-1/k)`` with
    ``k =`` :data:`PUMP_SHARPNESS` (quasi-static supply line).
    """
    d = prm[SUPPLY] - ph
    c = prm[CV] * xv
    x = c / prm[C_LINE]
    c = c / math.sqrt(1.0 + x * x)
    d0 = prm[D0]
    if d > d0:
        sq = math.sqrt(d)
        q, dq = c * sq, -c / (2.0 * sq)
    else:
        # laminar near zero drop (continuous value and slope at d0 up to a factor)
        k = c / math.sqrt(d0)
        q, dq = k * d, -k
    x = q / prm[Q_PUMP]
    x = x * x
    w = 1.0 / math.sqrt(math.sqrt(1.0 + x * x))  # (1 + x^k)^(-1/k) for k = 4, without pow
    w2 = w * w
    return q * w, dq * (w2 * w2 * w)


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
    if s[PHASE] == FILLING and s[VF] >= full_volume(prm):
        s[PHASE] = PACKING
    if s[PHASE] == PACKING and 2.0 * math.sqrt(s[SG]) >= 0.999 * prm[GATE_H]:
        s[PHASE] = HOLDING
        s[TFREEZE] = s[T]
        s[PFREEZE] = s[P]


@njit
def substep(s, c, prm, u, h):
    """Advance the state by ``h`` seconds at the valve opening ``u`` (%)."""
    r = prm[RATIO]
    # valve spool: exact first-order lag toward u/100 (or the second-order spool)
    s[XV], s[XV_RATE] = spool_after(s, prm, u, h)
    ph, p = s[PH], s[P]
    beta = prm[BETA]
    m = 1.0 / prm[N_POWER] - 1.0
    rho = prm[RHO]
    sealed = s[PHASE] == HOLDING
    # lumped capacitance of the hydraulic node, in p_h units (cm^3/MPa)
    v_b = s[MB] / (rho * (1.0 + r * ph / beta))
    c_h = prm[V_OIL] / prm[BETA_OIL] + r * r * v_b / beta
    qv, dqv = valve_flow(prm, s[XV], ph)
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
    qi, dqi = melt_flow(prm, r * ph - p, r_in, prm[S_DELIVERY], m)
    # advancing front
    cavity_volume = prm[LENGTH] * prm[WIDTH] * prm[THICK]
    full = full_volume(prm)
    filling = s[VF] < full
    if filling:
        vr = prm[V_RUNNER]
        if prm[FILL] == FLOW_LENGTH:
            cavity = prm[R_CAVITY_FRONT] * flow_length_integral(s, c, prm, s[VF], s[TCAV])
            cavity = cavity / cavity_volume
        else:
            gap = skin_gap(prm, c, s[TCAV])
            cavity = prm[R_CAVITY_FRONT] * max(s[VF] - vr, 0.0) / cavity_volume / gap**3
        r_front = c[AT] * (prm[R_RUNNER_FRONT] * min(s[VF], vr) / vr + cavity)
        qf, dqf = melt_flow(prm, p, max(r_front, 1e-6), prm[S_FRONT], m)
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
    vf0, t0 = s[VF], s[TCAV]
    if filling:
        qf_new = max(qf + dqf * d2, 0.0)
        s[VF] = min(s[VF] + qf_new * h, full, s[MC] / rho)
    ring(s, c, prm, h, ph_new)
    s[PH] = ph_new
    # pressure from the equation of state of the node (mass-consistent)
    s[P] = eos_pressure(s, prm)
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
        if prm[FILL] == FLOW_LENGTH:
            record_arrivals(s, prm, max(vf0, prm[V_RUNNER]), t0)
    s[T] += h
    update_phase(s, prm)


#: Integrator codes: TR-BDF2 (second order, default) and the first-order
#: linearly implicit Euler kept as the named reference.
TRBDF2, EULER = 0, 1
#: TR-BDF2's gamma = 2 - sqrt(2) (L-stable; both stages share the matrix I - d h J).
GAMMA = 2.0 - math.sqrt(2.0)
D_TR = GAMMA / 2.0
A_BDF = 1.0 / (GAMMA * (2.0 - GAMMA))
B_BDF = -((1.0 - GAMMA) ** 2) / (GAMMA * (2.0 - GAMMA))
#: Newton iterations per stage (at most) and their convergence test on p_h and p
#: (a fraction of the step tolerance).
NEWTON_MAX, NEWTON_TOL = 8, 1e-1
#: Floor on the contraction rate carried over to the first update of a stage.
RATE_MIN = 1e-2


@njit(inline="always")
def rates(s, c, prm, xv, ph, mc, vf, sg, tcav, filling):
    """Right-hand side of the unsealed press in mass coordinates.

    Returns ``(f_ph, f_mc, f_vf, f_sg, f_ring, j)`` where the ``f_*`` are the
    time derivatives of ``p_h`` (MPa/s), the cavity melt mass ``m_c`` (g/s),
    the filled volume ``V_f`` (cm^3/s), the gate skin squared (cm^2/s) and the
    check-ring back-flow (g/s), and ``j`` the 3 x 3 Jacobian of
    ``(f_ph, f_mc, f_vf)`` in ``(p_h, m_c, V_f)`` (9 values, row major;
    the hydraulic capacitance and the gate resistance frozen: Newton's method
    needs only an approximate Jacobian).
    """
    r = prm[RATIO]
    beta = prm[BETA]
    rho = prm[RHO]
    m = 1.0 / prm[N_POWER] - 1.0
    p_mc = beta / (rho * vf)
    p = p_mc * mc - beta
    p_vf = -(beta + p) / vf
    v_b = s[MB] / (rho * (1.0 + r * ph / beta))
    c_h = prm[V_OIL] / prm[BETA_OIL] + r * r * v_b / beta
    qv, dqv = valve_flow(prm, xv, ph)
    c_leak = prm[C_LEAK] + r * r * c[CRING]
    hg = prm[GATE_H]
    open_frac = max(1.0 - 2.0 * math.sqrt(max(sg, 0.0)) / hg, 1e-3)
    r_in = (
        prm[R_DELIVERY]
        * c[AT]
        * (1.0 - prm[GATE_SHARE] + prm[GATE_SHARE] / (open_frac * open_frac * open_frac))
    )
    qi, dqi = melt_flow(prm, r * ph - p, r_in, prm[S_DELIVERY], m)
    if s[MB] <= 0.0 and qi > 0.0:
        qi = dqi = 0.0  # the barrel is empty
    vr = prm[V_RUNNER]
    qf = dqf = dqf_dvf = 0.0
    if filling:
        cavity_volume = prm[LENGTH] * prm[WIDTH] * prm[THICK]
        if prm[FILL] == FLOW_LENGTH:
            # the front's own channel is open: the resistance grows at the gap-free rate
            r_cav = prm[R_CAVITY_FRONT] / cavity_volume
            cavity = r_cav * flow_length_integral(s, c, prm, vf, tcav)
        else:
            gap = skin_gap(prm, c, tcav)
            r_cav = prm[R_CAVITY_FRONT] / (cavity_volume * gap * gap * gap)
            cavity = r_cav * max(vf - vr, 0.0)
        r_front = c[AT] * (prm[R_RUNNER_FRONT] * min(vf, vr) / vr + cavity)
        qf, dqf = melt_flow(prm, p, max(r_front, 1e-6), prm[S_FRONT], m)
        if not qf > 0:
            qf = dqf = 0.0
        elif r_front > 1e-6:
            # the front resistance grows with the filled volume
            dr = prm[R_RUNNER_FRONT] / vr if vf < vr else r_cav
            dqf_dvf = -qf / r_front * c[AT] * dr
    f_sg = 0.0
    if vf >= vr:
        f_sg = 2.0 * prm[KAPPA_G] * c[SKIN] - 2.0 * prm[EROSION] * abs(qi) * sg
    f_ph = (qv - c_leak * ph - r * qi) / c_h
    f_ring = rho * c[CRING] * r * ph
    a = r * dqi / c_h
    j = (
        (dqv - c_leak - r * r * dqi) / c_h, a * p_mc, a * p_vf,
        rho * r * dqi, -rho * dqi * p_mc, -rho * dqi * p_vf,
        0.0, dqf * p_mc, dqf * p_vf + dqf_dvf,
    )  # fmt: skip
    return f_ph, rho * qi, qf, f_sg, f_ring, j


@njit(inline="always")
def _solve3(j, gh, b0, b1, b2):
    """Solve ``(I - gh J) x = b`` for the 3 x 3 ``J`` (Cramer's rule)."""
    m00, m01, m02 = 1.0 - gh * j[0], -gh * j[1], -gh * j[2]
    m10, m11, m12 = -gh * j[3], 1.0 - gh * j[4], -gh * j[5]
    m20, m21, m22 = -gh * j[6], -gh * j[7], 1.0 - gh * j[8]
    c0 = m11 * m22 - m12 * m21
    c1 = m12 * m20 - m10 * m22
    c2 = m10 * m21 - m11 * m20
    r = 1.0 / (m00 * c0 + m01 * c1 + m02 * c2)
    x0 = (b0 * c0 + m01 * (b2 * m12 - b1 * m22) + m02 * (b1 * m21 - b2 * m11)) * r
    x1 = (m00 * (b1 * m22 - b2 * m12) + b0 * c1 + m02 * (b2 * m10 - b1 * m20)) * r
    x2 = (m00 * (b2 * m11 - b1 * m21) + m01 * (b1 * m20 - b2 * m10) + b0 * c2) * r
    return x0, x1, x2


@njit
def _newton(s, c, prm, xv, filling, tc, h, b0, b1, b2, b3, b4, z0, z1, z2, sg_pred, rate):
    """Solve ``z = b + d h f(z)`` (one TR-BDF2 stage) by Newton's method.

    ``b`` = (p_h, m_c, V_f, skin^2, ring mass) is the stage's explicit part;
    ``z`` starts at (z0, z1, z2). The gate skin (slow) is held at the
    second-order prediction ``sg_pred`` during the iteration and then updated
    from the converged stage. The iteration stops when the update is below
    :data:`NEWTON_TOL` times the tolerance, or when the error it leaves,
    ``rate / (1 - rate)`` times the update with ``rate`` the observed
    contraction (Hairer and Wanner 1996, IV.8), is; the first update of the
    stage uses the ``rate`` passed in (that of the stage before, at least
    :data:`RATE_MIN`). Returns the stage ``(p_h, m_c, V_f, skin^2, ring mass,
    f_ph, f_mc, f_vf, f_sg, f_ring, J, converged, rate)`` with ``f`` and its
    Jacobian ``J`` at the solution.
    """
    dh = D_TR * h
    ok = False
    ntol = NEWTON_TOL * prm[TOL]
    f0 = f1 = f2 = fs = fr = 0.0
    j = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    size = 0.0
    rate = max(rate, RATE_MIN)
    for k in range(NEWTON_MAX):
        vf = max(z2, s[VF])
        f0, f1, f2, fs, fr, j = rates(s, c, prm, xv, z0, z1, vf, sg_pred, tc, filling)
        d0, d1, d2 = _solve3(j, dh, b0 + dh * f0 - z0, b1 + dh * f1 - z1, b2 + dh * f2 - z2)
        z0, z1, z2 = z0 + d0, z1 + d1, z2 + d2
        dp = prm[BETA] / (prm[RHO] * vf) * (d1 - z1 / vf * d2)
        previous, size = size, max(abs(d0), abs(dp))
        if k > 0:
            rate = size / previous if previous > 0.0 else 0.0
        if size < ntol or (rate < 0.5 and rate / (1.0 - rate) * size < ntol):
            ok = True
            break
    if not (abs(z0) < 1e300 and abs(z1) < 1e300 and abs(z2) < 1e300):
        ok = False
        z0, z1, z2 = s[PH], s[MC], s[VF]
    # f at the solution from the stage equation itself, z = b + d h f(z)
    f0, f1, f2 = (z0 - b0) / dh, (z1 - b1) / dh, (z2 - b2) / dh
    return z0, z1, z2, b3 + dh * fs, b4 + dh * fr, f0, f1, f2, fs, fr, j, ok, rate


@njit
def trbdf2_trial(s, c, prm, u, h):
    """One TR-BDF2 step of ``h`` s from ``s`` (not modified).

    Trapezoidal rule to ``t + gamma h``, then BDF2 to ``t + h`` (Bank et al.
    1985; Hosea and Shampine 1996), ``gamma = 2 - sqrt(2)``, each stage solved
    by Newton's method on ``(p_h, m_c, V_f)`` (the stiff compressible pair, in
    mass coordinates so that melt mass moves exactly) with the gate skin and
    the check-ring flow carried along; the valve spool is exact at the stage
    times (:func:`spool_after`). The rates at ``s`` come from the state when the step before left
    them there (``F_OK``), else from :func:`rates`. Returns ``((x_v, p_h, m_c,
    V_f, skin^2, ring mass moved, spool velocity), err, end)`` with ``err`` the error estimate
    over ``tolerance`` (1e300 when Newton's method did not converge) and
    ``end`` the rates at the end of the step and the last stage's contraction
    rate (``F_PH`` .. ``F_RING``, ``RATE`` of the next state).
    """
    xv0 = s[XV]
    xvg, _ = spool_after(s, prm, u, GAMMA * h)
    xv1, xr1 = spool_after(s, prm, u, h)
    filling = s[VF] < full_volume(prm)
    ph, mc, vf, sg, tc = s[PH], s[MC], s[VF], s[SG], s[TCAV]
    if s[F_OK] == 1.0:
        f0, f1, f2, fs, fr = s[F_PH], s[F_MC], s[F_VF], s[F_SG], s[F_RING]
    else:
        f0, f1, f2, fs, fr, _ = rates(s, c, prm, xv0, ph, mc, vf, sg, tc, filling)
    dh = D_TR * h
    gate = vf >= prm[V_RUNNER]
    g = _newton(
        s, c, prm, xvg, filling, tc + GAMMA * h if gate else tc, h,
        ph + dh * f0, mc + dh * f1, vf + dh * f2, sg + dh * fs, dh * fr,
        ph + GAMMA * h * f0, mc + GAMMA * h * f1, vf + GAMMA * h * f2,
        sg + GAMMA * h * fs, s[RATE] if s[RATE] > 0.0 else 1.0,
    )  # fmt: skip
    e = 1.0 / GAMMA  # linear extrapolation of the first stage as Newton's start
    n = _newton(
        s, c, prm, xv1, filling, tc + h if gate else tc, h,
        A_BDF * g[0] + B_BDF * ph, A_BDF * g[1] + B_BDF * mc, A_BDF * g[2] + B_BDF * vf,
        A_BDF * g[3] + B_BDF * sg, A_BDF * g[4],
        ph + e * (g[0] - ph), mc + e * (g[1] - mc), vf + e * (g[2] - vf),
        sg + e * (g[3] - sg), g[12],
    )  # fmt: skip
    # error estimate: the embedded third-order solution minus the step,
    # h ((1 - 4w)/3 f_n + f_g/3 - 2d/3 f_n+1) with w = sqrt(2)/4, filtered by
    # (I - d h J)^-1 (Shampine), in MPa on p_h and p
    w = math.sqrt(2.0) / 4.0
    ca, cb, cc = h * (1.0 - 4.0 * w) / 3.0, h / 3.0, -h * 2.0 * D_TR / 3.0
    e0, e1, e2 = _solve3(
        n[10], dh, ca * f0 + cb * g[5] + cc * n[5], ca * f1 + cb * g[6] + cc * n[6],
        ca * f2 + cb * g[7] + cc * n[7],
    )  # fmt: skip
    vfn = max(n[2], vf)
    e_p = prm[BETA] / (prm[RHO] * vfn) * (e1 - n[1] / vfn * e2)
    err = max(abs(e0), abs(e_p)) / prm[TOL]
    if not (g[11] and n[11] and err < 1e300):
        err = 1e300
    trial = (xv1, n[0], n[1], n[2], n[3], n[4], xr1)
    return trial, err, (n[5], n[6], n[7], n[8], n[9], n[12])


@njit
def commit(s, prm, h, trial):
    """Write a :func:`trbdf2_trial` into ``s`` with the physical limits and phases."""
    xv, ph, mc, vf, sg, dring, s[XV_RATE] = trial
    rho = prm[RHO]
    full = full_volume(prm)
    vf0, t0 = s[VF], s[TCAV]
    s[XV] = xv
    s[PH] = min(max(ph, 0.0), prm[SUPPLY])
    dm = min(mc - s[MC], s[MB])  # cannot deliver more melt than the barrel holds
    dm = max(dm, -s[MC])
    s[MB] -= dm
    s[MC] += dm
    dring = min(max(dring, 0.0), s[MB])
    s[MB] -= dring
    s[MRING] += dring
    if s[VF] < full:
        s[VF] = min(max(vf, s[VF]), full, s[MC] / rho)
    s[P] = eos_pressure(s, prm)
    if s[VF] >= prm[V_RUNNER]:
        s[TCAV] += h
        if prm[FILL] == FLOW_LENGTH:
            record_arrivals(s, prm, max(vf0, prm[V_RUNNER]), t0)
    s[SG] = max(sg, 0.0)
    s[T] += h
    update_phase(s, prm)


@njit
def event_fraction(s, prm, trial):
    """Fraction of a trial step at which the first phase event happens (1 if none).

    Events: melt reaching the gate sensor (``V_f`` crosses the runner volume),
    switch-over (``V_f`` reaches the full volume) and gate freeze-off (the skin
    closes the gate); each located by linear interpolation within the step.
    Returns ``(theta, code)`` with code 0 (none), 1 (gate), 2 (full), 3 (freeze).
    """
    vr = prm[V_RUNNER]
    full = full_volume(prm)
    sg_freeze = (0.4995 * prm[GATE_H]) ** 2
    theta, code = 1.0, 0
    vf0, vf1, sg0, sg1 = s[VF], trial[3], s[SG], trial[4]
    if vf0 < vr < vf1:
        theta, code = (vr - vf0) / (vf1 - vf0), 1
    if vf0 < full < vf1:
        th = (full - vf0) / (vf1 - vf0)
        if th < theta:
            theta, code = th, 2
    if s[PHASE] == PACKING and sg0 < sg_freeze < sg1:
        th = (sg_freeze - sg0) / (sg1 - sg0)
        if th < theta:
            theta, code = th, 3
    return theta, code


@njit
def snap_event(s, prm, code):
    """Put the crossing variable of event ``code`` exactly on its level."""
    vr = prm[V_RUNNER]
    if code == 1:
        s[VF] = max(s[VF], vr)
    elif code == 2:
        s[VF] = full_volume(prm)
    elif code == 3:
        s[SG] = max(s[SG], (0.4995 * prm[GATE_H]) ** 2 * (1.0 + 1e-12))
    if code != 3:
        s[P] = eos_pressure(s, prm)
    update_phase(s, prm)


#: First TR-BDF2 step of a cycle (s) and the smallest step the controller takes.
H_START, H_MIN = 1e-4, 1e-7
#: Largest growth of the step proposal after an accepted step (a small cap traps
#: the steps: growth from an equal split of the interval never reaches the whole interval).
GROWTH = 5.0


@njit(inline="always")
def _near(a, b):
    """``a`` equals ``b`` up to the rounding of a sum (1e-12 relative)."""
    return abs(a - b) <= 1e-12 * abs(b)


@njit
def trbdf2_interval(s, c, prm, u, dt, h_max):
    """Advance one interval ``dt`` with error-controlled TR-BDF2 steps <= ``h_max``.

    A step is accepted when its error estimate on ``p_h`` and ``p`` is below
    ``tolerance`` (MPa). A rejected step is retried at ``0.9 h err^(-1/3)``
    (at least ``0.2 h``); after an accepted one the proposal grows by that
    factor up to :data:`GROWTH` but does not shrink. The rest of the interval
    is split into equal steps no longer than the proposal. The proposal is kept
    in the state (``H``) from one interval to the next, and so are the rates
    at the end of the last step (first same as last: the next step starts
    from them instead of a new evaluation, unless the limits of :func:`commit`,
    an event or a change of phase moved the state off the step's solution), so
    the steps are a function of the state alone.
    When the melt reaches the gate sensor, the cavity fills (switch-over) or
    the gate freezes within an accepted step, the step is cut at the crossing
    (linear interpolation) so the phase changes at the right instant.
    """
    remaining = dt
    h = s[H] if s[H] > 0.0 else H_START
    while remaining > 0.0:
        if s[PHASE] == HOLDING:
            substep(s, c, prm, u, remaining)
            break
        # equal steps to the end of the interval (no sliver of a last step)
        hh = remaining / math.ceil(remaining / min(h, h_max) * (1.0 - 1e-9))
        trial, err, f_end = trbdf2_trial(s, c, prm, u, hh)
        rejected = err > 1.0 and hh > H_MIN
        if rejected or h < h_max:  # (a proposal at h_max cannot grow: no factor needed)
            factor = min(GROWTH, max(0.2, 0.9 * max(err, 1e-12) ** (-1.0 / 3.0)))
            if rejected:
                h = hh * factor
                continue
            h = max(h, hh * factor)
        theta, code = event_fraction(s, prm, trial)
        cut = code and theta > 1e-9
        if cut:
            hh = theta * hh
            trial, _, f_end = trbdf2_trial(s, c, prm, u, hh)
        phase = s[PHASE]
        commit(s, prm, hh, trial)
        if cut:
            snap_event(s, prm, code)
        s[F_OK] = 0.0
        on_solution = _near(s[PH], trial[1]) and _near(s[MC], trial[2]) and _near(s[VF], trial[3])
        if not cut and s[PHASE] == phase and on_solution:
            s[F_OK] = 1.0
            s[F_PH], s[F_MC], s[F_VF], s[F_SG], s[F_RING], s[RATE] = f_end
        remaining -= hh
    s[H] = min(h, h_max)


@njit
def step(s, c, prm, u, dt, n_sub, method=TRBDF2):
    """Hold the opening ``u`` (%) for one interval ``dt`` (``n_sub`` substeps).

    ``method`` :data:`TRBDF2` (default, second order) or :data:`EULER` (the
    first-order linearly implicit reference). After gate freeze-off (holding)
    the sealed cavity is analytic and the hydraulic node is advanced by one
    exponential step of the whole interval, whatever the method.
    """
    # the kernels below get the data pointers: no reference counting inside
    _step(pointer(s), pointer(c), pointer(prm), u, dt, n_sub, method)


@njit
def _step(s, c, prm, u, dt, n_sub, method):
    if s[PHASE] == HOLDING:
        substep(s, c, prm, u, dt)
        return
    if method == TRBDF2:
        trbdf2_interval(s, c, prm, u, dt, dt / n_sub)
        return
    h = dt / n_sub
    for _ in range(n_sub):
        substep(s, c, prm, u, h)


@njit
def open_loop(s, c, prm, u, dt, n_sub, method, draws, sd, sd_n, q, out, phase):
    """Run a fixed valve profile ``u`` (%, one per interval) from state ``s``.

    The compiled form of :func:`molding.press.machine.run_cycle` for a constant or
    array policy: ``draws`` holds the two standard normal draws per interval
    (cavity then nozzle transducer, the order of the one-at-a-time machine);
    ``out`` (7 x n) receives ``t, u, p, p_true, p_n, p_h, fill`` and ``phase``
    the phase codes.
    """
    vr = prm[V_RUNNER]
    vcav = prm[LENGTH] * prm[WIDTH] * prm[THICK]
    for k in range(u.shape[0]):
        step(s, c, prm, u[k], dt, n_sub, method)
        p = s[P] if s[PHASE] != RUNNER else 0.0
        out[0, k] = s[T]
        out[1, k] = u[k]
        out[2, k] = sensor(p, sd, q, draws[2 * k])
        out[3, k] = s[P]
        out[4, k] = sensor(prm[RATIO] * s[PH], sd_n, q, draws[2 * k + 1])
        out[5, k] = s[PH]
        out[6, k] = min(max((s[VF] - vr) / vcav, 0.0), 1.0)
        phase[k] = int(s[PHASE])


@njit
def sensor(p, sd, q, draw):
    """Transducer reading: ``p + sd * draw``, quantised to ``q`` (if > 0), >= 0 (MPa)."""
    y = p + sd * draw
    if q > 0:
        y = q * round(y / q)
    return max(y, 0.0)
