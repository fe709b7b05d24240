"""The algorithms' compiled kernels: the one implementation of each block of the loop.

Recursive least squares with every safeguard (:func:`rls_update`, eq 19), the pole-placement
design and law of the self-tuning regulator (:func:`str_design`, :func:`str_output`, eqs
26-31) and its per-sample logic (:func:`str_step`), the fixed RST controller
(:func:`rst_step`), the digital filter (:func:`filter_step`) and the set-point with its
take-over and switch-over schedule (:func:`setpoint`, :func:`setpoint_schedule`, eqs 32-33),
written on scalars and small arrays so that numba compiles them. The classes
(:class:`~molding.algorithms.estimation.RecursiveLeastSquares`,
:class:`~molding.algorithms.controllers.SelfTuningRegulator`,
:class:`~molding.algorithms.rst.RSTController`,
:class:`~molding.algorithms.filters.DigitalFilter`) validate, hold the state and call them;
the compiled closed-loop cycle (:mod:`molding.experiments.compiled`) and the batch engine
(:mod:`molding.experiments.batch`) compose them. State and settings travel as vectors whose
slots are named here (``OPT_*``, ``ST_*``, ``CFG_*``, ``MEM_*``, ``RST_*``, ``SCHED_*``).
Pressures in MPa, valve opening in %, time in s.
"""

from __future__ import annotations

import math

import numpy as np

from molding.utils.jit import njit

#: Condition number (of the equations with unit-norm columns) above which a pole-placement
#: design is singular: :func:`str_design` and
#: :func:`molding.algorithms.controllers.solve_diophantine`.
COND_MAX = 1e12


#: Slots of the options vector of :func:`rls_update` (NaN: the safeguard is off), as
#: :meth:`molding.algorithms.estimation.RecursiveLeastSquares.kernel_options` fills it.
(OPT_DEAD_ZONE, OPT_OUTLIER, OPT_DIRECTIONAL, OPT_RESET, OPT_CONSTANT_TRACE, OPT_EIG_MAX,
 OPT_EIG_MIN, OPT_WARMUP, OPT_MAX_REJECTED, OPT_SCALE_FORGETTING, N_OPTIONS) = range(11)  # fmt: skip
#: Slots of the state vector of :func:`rls_update`: updates done, the outlier guard's squared
#: scale and current run of rejections, and the updates skipped by the dead zone, by the
#: outlier guard, and the covariance resets.
ST_UPDATES, ST_SCALE2, ST_REJECTED, ST_DEAD, ST_OUTLIERS, ST_RESETS, N_STATE = range(7)
#: The outlier guard's constants: its scale's forgetting factor, the updates always accepted
#: at the start, and the longest run of rejections before a sample is accepted.
OUTLIER_SCALE_FORGETTING, OUTLIER_WARMUP, OUTLIER_MAX_REJECTED = 0.95, 10, 3


@njit
def _outlier(err, opts, state):
    """The outlier guard on the a-priori error ``err``: updates its scale, returns True to
    skip the update."""
    limit2 = opts[OPT_OUTLIER] ** 2 * state[ST_SCALE2]
    warm = state[ST_UPDATES] >= opts[OPT_WARMUP]
    outlier = warm and err * err > limit2 and state[ST_REJECTED] < opts[OPT_MAX_REJECTED]
    if not outlier and state[ST_REJECTED] >= opts[OPT_MAX_REJECTED]:
        state[ST_SCALE2] = err * err  # a persistent change, not an outlier: restart the scale
    else:
        e2 = min(err * err, limit2) if warm else err * err
        a = opts[OPT_SCALE_FORGETTING]
        state[ST_SCALE2] = a * state[ST_SCALE2] + (1.0 - a) * e2
    state[ST_REJECTED] = state[ST_REJECTED] + 1.0 if outlier else 0.0
    return outlier


@njit
def _eigh(P):
    """Eigenvalues ``w`` and eigenvectors ``q`` (columns) of the small symmetric ``P``, by
    cyclic Jacobi rotations to machine precision (no LAPACK: numba compiles its binding
    slowly, and the covariance of an ARX model is a few parameters wide)."""
    n = P.shape[0]
    a = P.copy()
    q = np.eye(n)
    for _ in range(50):
        off = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                off += a[i, j] * a[i, j]
        scale = 0.0
        for i in range(n):
            scale += a[i, i] * a[i, i]
        if off <= 1e-32 * scale or off == 0.0:
            break
        for k in range(n - 1):
            for m in range(k + 1, n):
                if a[k, m] == 0.0:
                    continue
                theta = (a[m, m] - a[k, k]) / (2.0 * a[k, m])
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for i in range(n):  # columns k, m of a
                    aik, aim = a[i, k], a[i, m]
                    a[i, k], a[i, m] = c * aik - s * aim, s * aik + c * aim
                for i in range(n):  # rows k, m of a
                    aki, ami = a[k, i], a[m, i]
                    a[k, i], a[m, i] = c * aki - s * ami, s * aki + c * ami
                for i in range(n):
                    qik, qim = q[i, k], q[i, m]
                    q[i, k], q[i, m] = c * qik - s * qim, s * qik + c * qim
    w = np.empty(n)
    for i in range(n):
        w[i] = a[i, i]
    return w, q


@njit
def _clip_eigenvalues(P, lo, hi):
    """P with its eigenvalues clipped to ``[lo, hi]`` (NaN: no bound), symmetrised."""
    w, q = _eigh(P)
    n = P.shape[0]
    for i in range(n):
        if not math.isnan(lo):
            w[i] = max(w[i], lo)
        if not math.isnan(hi):
            w[i] = min(w[i], hi)
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for m in range(n):
                acc += q[i, m] * w[m] * q[j, m]
            P[i, j] = acc
    for i in range(n):
        for j in range(i + 1, n):
            P[i, j] = P[j, i] = 0.5 * (P[i, j] + P[j, i])


@njit
def rls_update(th, P, phi, y, lam, trace_max, P0, opts, state, work):
    """One RLS update (eq 19) of ``th`` (n,) and ``P`` (n, n) in place; returns e(k).

    The one implementation of :class:`molding.algorithms.estimation.RecursiveLeastSquares`
    (which documents each safeguard), of the batch engine and of the compiled closed-loop
    cycle. In order: the dead zone and the outlier guard (which skip the update), the update
    with exponential or directional forgetting (P symmetrised), covariance resetting to
    ``P0``, the eigenvalue floor and ceiling, then constant trace or the ceiling
    ``trace_max`` on trace(P). ``opts`` (:data:`N_OPTIONS`, :func:`plain_options` for none)
    selects the safeguards, ``state`` (:data:`N_STATE`) holds their counters, ``work`` is
    scratch space of shape (2, n) (no allocation per sample). Sums run in index order.
    """
    n = th.shape[0]
    pred = 0.0
    for i in range(n):
        pred += phi[i] * th[i]
    err = y - pred
    if not math.isnan(opts[OPT_DEAD_ZONE]) and abs(err) <= opts[OPT_DEAD_ZONE]:
        state[ST_DEAD] += 1.0
        return err
    if not math.isnan(opts[OPT_OUTLIER]) and _outlier(err, opts, state):
        state[ST_OUTLIERS] += 1.0
        return err
    pphi, gain = work[0], work[1]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += P[i, j] * phi[j]
        pphi[i] = acc
    r = 0.0
    for i in range(n):
        r += phi[i] * pphi[i]
    if opts[OPT_DIRECTIONAL] != 0.0:  # Kulhavy: forget only along phi
        g = err / (1.0 + r)
        for i in range(n):
            th[i] = th[i] + pphi[i] * g
        if r > 0.0:
            eps = lam - (1.0 - lam) / r
            f = eps / (1.0 + eps * r)
            for i in range(n):
                for j in range(n):
                    P[i, j] = P[i, j] - pphi[i] * pphi[j] * f
        for i in range(n):
            for j in range(i + 1, n):
                P[i, j] = P[j, i] = 0.5 * (P[i, j] + P[j, i])
    else:
        inv_den = 1.0 / (lam + r)
        for i in range(n):
            gain[i] = pphi[i] * inv_den
            th[i] = th[i] + gain[i] * err
        # (P - gain pphi^T) / lam, symmetrised: each pair (i, j), (j, i) from both halves
        half = 0.5 / lam  # one division per update, not one per element
        for i in range(n):
            for j in range(i, n):
                P[i, j] = P[j, i] = half * (
                    (P[i, j] - gain[i] * pphi[j]) + (P[j, i] - gain[j] * pphi[i])
                )
    state[ST_UPDATES] += 1.0
    reset = opts[OPT_RESET]
    if reset > 0.0 and state[ST_UPDATES] % reset == 0.0:
        for i in range(n):
            for j in range(n):
                P[i, j] = P0[i, j]
        state[ST_RESETS] += 1.0
    tr = 0.0
    for i in range(n):
        tr += P[i, i]
    eig_max, eig_min = opts[OPT_EIG_MAX], opts[OPT_EIG_MIN]
    # trace(P) bounds the largest eigenvalue: no eigendecomposition when it can be skipped
    if not math.isnan(eig_min) or (not math.isnan(eig_max) and tr > eig_max):
        _clip_eigenvalues(P, eig_min, eig_max)
        tr = 0.0
        for i in range(n):
            tr += P[i, i]
    f = opts[OPT_CONSTANT_TRACE] / tr if not math.isnan(opts[OPT_CONSTANT_TRACE]) else 1.0
    if math.isnan(opts[OPT_CONSTANT_TRACE]) and tr > trace_max:
        f = trace_max / tr
    if f != 1.0:
        for i in range(n):
            for j in range(n):
                P[i, j] *= f
    return err


@njit
def rls_run(th, P, phis, targets, lam, trace_max, history, errors):
    """:func:`rls_update` without safeguards over the rows of ``phis``, recording estimates
    and a-priori errors."""
    n = th.shape[0]
    work = np.empty((2, n))
    P0, opts, state = np.zeros((n, n)), plain_options(), np.zeros(N_STATE)
    for k in range(phis.shape[0]):
        errors[k] = rls_update(th, P, phis[k], targets[k], lam, trace_max, P0, opts, state, work)
        for i in range(n):  # not history[k] = th: an array assignment compiles shape checks
            history[k, i] = th[i]


@njit
def plain_options():
    """The options vector of :func:`rls_update` with every safeguard off (the trace ceiling
    alone)."""
    opts = np.full(N_OPTIONS, np.nan)
    opts[OPT_DIRECTIONAL], opts[OPT_RESET] = 0.0, 0.0
    opts[OPT_WARMUP], opts[OPT_MAX_REJECTED] = OUTLIER_WARMUP, OUTLIER_MAX_REJECTED
    opts[OPT_SCALE_FORGETTING] = OUTLIER_SCALE_FORGETTING
    return opts


@njit
def filter_step(b, a, z, x):
    """One sample ``x`` through the causal IIR filter ``A(z^-1) x_f = B(z^-1) x`` (``a[0] = 1``,
    ``b`` and ``a`` of one length, transposed direct form II as :func:`scipy.signal.lfilter`):
    updates the state ``z`` (``len(b) - 1``) in place and returns ``x_f``. The arithmetic of
    :class:`molding.algorithms.filters.DigitalFilter`."""
    n = z.shape[0]
    if n == 0:
        return b[0] * x
    y = b[0] * x + z[0]
    for i in range(n - 1):
        z[i] = b[i + 1] * x - a[i + 1] * y + z[i + 1]
    z[n - 1] = b[n] * x - a[n] * y
    return y


@njit
def _cond2(m00, m01, m10, m11):
    """2-norm condition number of a 2 x 2 matrix (inf if singular)."""
    f2 = m00 * m00 + m01 * m01 + m10 * m10 + m11 * m11
    det = abs(m00 * m11 - m01 * m10)
    if det == 0.0:
        return math.inf
    disc = math.sqrt(max(f2 * f2 - 4.0 * det * det, 0.0))
    smax2 = 0.5 * (f2 + disc)
    smin2 = det * det / smax2
    return math.sqrt(smax2 / smin2)


@njit
def str_design(a1, b1, t1, alpha, b1_min, design):
    """Controller design from ``[a1, b1]`` into ``design = [h, g0, f1]`` (in place).

    Plain STR (``alpha`` NaN): eq (26), ``h = (1 - t1)/b1``, ``g0 = -(t1 + a1)/b1``.
    Observer form: ``F A + z^-1 B G = T A_o`` with ``F = 1 + f1 z^-1``, ``G = g0``;
    a singular design (A and z^-1 B sharing a root) keeps the previous one.
    Returns False when the design was kept.
    """
    if abs(b1) < b1_min:
        b1 = b1_min if b1 >= 0 else -b1_min
    h = (1.0 - t1) / b1
    if math.isnan(alpha):
        design[0], design[1], design[2] = h, -(t1 + a1) / b1, 0.0
        return True
    # F A + z^-1 B G = T A_o in (f1, g0): columns (1, a1) and (b1, 0), scaled to unit norm
    n0 = math.sqrt(1.0 + a1 * a1)
    if _cond2(1.0 / n0, 1.0 if b1 > 0 else -1.0, a1 / n0, 0.0) > COND_MAX:
        return False
    rhs0 = (-alpha - t1) - a1
    f1 = t1 * alpha / a1
    design[0], design[1], design[2] = h, (rhs0 - f1) / b1, f1
    return True


@njit
def str_output(design, alpha, r, y, v_prev, r_prev, u_prev):
    """Preliminary output v(k) (%): eq (27) or the observer form of eqs (28)-(30)."""
    h, g0, f1 = design[0], design[1], design[2]
    if math.isnan(alpha):
        return h * r - g0 * y
    return alpha * v_prev + h * (r - alpha * r_prev) - g0 * y - (alpha + f1) * u_prev


#: Slots of the STR's settings vector (``cfg``) of :func:`str_step`.
(CFG_FORGETTING, CFG_TRACE_MAX, CFG_T1, CFG_ALPHA, CFG_U_MIN, CFG_U_MAX, CFG_B1_MIN, CFG_FILTER,
 N_CFG) = range(9)  # fmt: skip
#: Slots of the STR's memory (``mem``) of :func:`str_step`: whether a measurement was used,
#: the last (y, u, v, r) and the estimator's filtered (y, u), the last preliminary output v,
#: the samples skipped for a non-finite y, whether each measurement filter has started, and
#: the status of the last step.
(MEM_HAVE_Y, MEM_Y, MEM_U, MEM_V, MEM_R, MEM_YF, MEM_UF, MEM_V_OUT, MEM_SKIPPED, MEM_FY_ON,
 MEM_FU_ON, MEM_STATUS, N_MEM) = range(13)  # fmt: skip
#: ``CFG_FILTER`` codes: no measurement filter, the filtered reading in the loop, or only in
#: the estimator (same filter on y and u).
FILTER_NONE, FILTER_LOOP, FILTER_ESTIMATOR = 0, 1, 2
#: ``MEM_STATUS`` codes: a step done, or a non-finite output outside manual (the class raises).
STEP_OK, STEP_BAD_OUTPUT = 0, 1


@njit
def _filtered(fb, fa, fzi, fz, mem, j, x):
    """Measurement filter ``j`` (0: y, 1: u) on ``x``, started at steady state on its first
    sample (:class:`molding.algorithms.filters.DigitalFilter`)."""
    z = fz[j]
    if mem[MEM_FY_ON + j] == 0.0:
        for i in range(fzi.shape[0]):
            z[i] = fzi[i] * x
        mem[MEM_FY_ON + j] = 1.0
    return filter_step(fb, fa, z, x)


@njit(inline="always")  # inlined: the batch engine calls it every sample of every cycle
def str_step(cfg, mem, design, th, P, P0, opts, state, work, fb, fa, fzi, fz, r, y, u_manual,
             adapt):  # fmt: skip
    """One sample of the self-tuning regulator: measurement ``y(k)`` (MPa, NaN: missing),
    set-point ``r(k)`` (MPa) -> ``u(k)`` (%).

    The per-sample logic of :class:`molding.algorithms.controllers.SelfTuningRegulator`
    (which documents it), of the compiled closed-loop cycle and of the batch engine: a
    non-finite ``y`` holds the last u (the lower bound before any), the measurement filter
    (``cfg[CFG_FILTER]``), the estimator update with ``phi = [-y(k-1), u(k-1)]``
    (:func:`rls_update`, skipped when ``adapt`` is False), the redesign (:func:`str_design`),
    the control law (:func:`str_output`) and the saturation (eq 31); ``u_manual`` (not NaN)
    is applied instead, the controller state following it. ``mem`` (:data:`N_MEM`) and
    ``design`` are updated in place, and ``th, P, P0, opts, state`` are the estimator's;
    ``work`` is scratch of shape (3, 2); ``fb, fa, fzi`` the filter (``fz`` its two states,
    for y and for u). ``mem[MEM_STATUS]`` says whether the step was done.
    """
    mem[MEM_STATUS] = STEP_OK
    if not math.isfinite(y):
        mem[MEM_SKIPPED] += 1.0
        if mem[MEM_HAVE_Y] == 0.0:  # nothing applied yet: start from the lower bound
            mem[MEM_U] = cfg[CFG_U_MIN]
        return mem[MEM_U]
    filt = cfg[CFG_FILTER]
    y_ctl = y_est = y
    if filt != FILTER_NONE:
        y_est = _filtered(fb, fa, fzi, fz, mem, 0, y)
        if filt == FILTER_LOOP:
            y_ctl = y_est
    alpha = cfg[CFG_ALPHA]
    if mem[MEM_HAVE_Y] != 0.0 and adapt:
        phi = work[2]
        if filt == FILTER_ESTIMATOR:
            phi[0], phi[1] = -mem[MEM_YF], mem[MEM_UF]
        else:
            phi[0], phi[1] = -mem[MEM_Y], mem[MEM_U]
        rls_update(th, P, phi, y_est if filt == FILTER_ESTIMATOR else y_ctl, cfg[CFG_FORGETTING],
                   cfg[CFG_TRACE_MAX], P0, opts, state, work)  # fmt: skip
        str_design(th[0], th[1], cfg[CFG_T1], alpha, cfg[CFG_B1_MIN], design)
    vk = str_output(design, alpha, r, y_ctl, mem[MEM_V], mem[MEM_R], mem[MEM_U])
    mem[MEM_V_OUT] = vk
    if not math.isnan(u_manual):
        uk = u_manual
        mem[MEM_V] = uk
    else:
        if not math.isfinite(vk):
            mem[MEM_STATUS] = STEP_BAD_OUTPUT
            return math.nan
        uk = min(max(vk, cfg[CFG_U_MIN]), cfg[CFG_U_MAX])
        mem[MEM_V] = vk
    mem[MEM_HAVE_Y] = 1.0
    mem[MEM_Y], mem[MEM_U], mem[MEM_R] = y_ctl, uk, r
    if filt == FILTER_ESTIMATOR:
        mem[MEM_YF], mem[MEM_UF] = y_est, _filtered(fb, fa, fzi, fz, mem, 1, uk)
    return uk


@njit
def _past(poly, past, n):
    """``poly[1:n+1] @ past[:n]`` in the order of numpy's dot."""
    acc = 0.0
    for i in range(n):
        acc += poly[i + 1] * past[i]
    return acc


@njit
def _poly(poly, current, past):
    """``poly[0] current + poly[1:] @ past``."""
    return poly[0] * current + _past(poly, past, poly.shape[0] - 1)


@njit
def _shift(buf, x):
    for i in range(buf.shape[0] - 1, 0, -1):
        buf[i] = buf[i - 1]
    buf[0] = x


#: Slots of the RST controller's memory (``mem``) of :func:`rst_step`: whether a sample was
#: used, the last preliminary output v, the samples skipped for a non-finite y, the status.
RST_STARTED, RST_V, RST_SKIPPED, RST_STATUS, N_RST_MEM = range(5)


@njit
def rst_step(f, g, h, ao, diff, buf, mem, r, y, u_manual, u_min, u_max):
    """One sample of the fixed controller ``F u = H r - G y`` with saturation (eq 31), or of
    its observer form ``A_o v = H r - G y + (A_o - F) u`` when ``ao`` is not empty (``diff``
    is ``A_o - F``, padded): set-point ``r``, measurement ``y`` (MPa) -> ``u`` (%).

    The arithmetic of :class:`molding.algorithms.rst.RSTController` and of the compiled
    closed-loop cycle. ``buf`` (4 x order) holds the past r, y, u and v (the naive form's
    state is its own unsaturated v), newest first; ``mem`` (:data:`N_RST_MEM`). A non-finite
    ``y`` holds the last u; ``u_manual`` (not NaN) is applied, the state following it.
    """
    buf_r, buf_y, buf_u, buf_v = buf[0], buf[1], buf[2], buf[3]
    mem[RST_STATUS] = STEP_OK
    if not math.isfinite(y):
        mem[RST_SKIPPED] += 1.0
        return buf_u[0] if mem[RST_STARTED] != 0.0 else u_min
    vk = _poly(h, r, buf_r) - _poly(g, y, buf_y)
    if ao.shape[0] == 0:
        vk = vk - _past(f, buf_v, f.shape[0] - 1)
    else:
        vk = vk + _past(diff, buf_u, diff.shape[0] - 1)
        vk = vk - _past(ao, buf_v, ao.shape[0] - 1)
    mem[RST_V] = vk
    if not math.isnan(u_manual):
        uk = vstate = u_manual
    else:
        if not math.isfinite(vk):
            mem[RST_STATUS] = STEP_BAD_OUTPUT
            return math.nan
        uk, vstate = min(max(vk, u_min), u_max), vk
    _shift(buf_r, r)
    _shift(buf_y, y)
    _shift(buf_u, uk)
    _shift(buf_v, vstate)
    mem[RST_STARTED] = 1.0
    return uk


@njit
def setpoint(tau, p_of, slope, t_f, p_pp, tau_p):
    """Eqs (32)-(33): ramp ``p_of + slope tau`` up to ``t_f``, then the packing rise (MPa)."""
    if tau <= t_f:
        return p_of + slope * tau
    p_ef = p_of + slope * t_f
    return p_ef + (p_pp - p_ef) * (1.0 - math.exp(-max(tau - t_f, 0.0) / tau_p))


#: Slots of the set-point schedule's state (:func:`setpoint_schedule`): the take-over time
#: (s from injection start), the measured pressure then (MPa) and the filling time from
#: take-over to switch-over (s); NaN until they happen.
SCHED_T_START, SCHED_P_OF, SCHED_T_F, N_SCHED = range(4)


@njit
def setpoint_schedule(sched, t, y, fill, packing, dt, slope, p_pp, tau_p, start_fill):
    """The set-point (MPa) of a closed-loop cycle at ``t`` (s from injection start).

    Open loop (the measurement ``y`` itself) until the screw has filled ``start_fill`` of
    the cavity (``fill``, fraction); then the ramp of eq (32) from the pressure measured at
    take-over with ``slope`` (MPa/s) and, from the first ``packing`` sample, eq (33) towards
    ``p_pp`` with ``tau_p`` (s) (:func:`setpoint`). ``sched`` (:data:`N_SCHED`, NaN at the
    start of a cycle) keeps the take-over and switch-over instants; the schedule of every
    engine of the closed loop.
    """
    if math.isnan(sched[SCHED_T_START]) and fill >= start_fill:
        sched[SCHED_T_START], sched[SCHED_P_OF] = t, y
    t_start = sched[SCHED_T_START]
    if math.isnan(sched[SCHED_T_F]) and packing and not math.isnan(t_start) and t_start != 0.0:
        sched[SCHED_T_F] = max(t - t_start, dt)
    if math.isnan(t_start):
        return y
    t_f = sched[SCHED_T_F]
    return setpoint(t - t_start, sched[SCHED_P_OF], slope, min(1e6 if math.isnan(t_f) else t_f, 1e6),
                    p_pp, tau_p)  # fmt: skip
