"""Fixed-parameter RST controllers: integral action, anti-windup, PI, loop analysis.

Beyond the paper. The paper's STR (eqs 20-31) has ``F = 1``: no integral
action, so a model mismatch leaves a steady-state offset. Here the same
pole-placement design gets an integrator (``F`` containing ``1 - z^-1``,
solved with :func:`molding.algorithms.controllers.solve_diophantine`), and the control
law ``F u = H r - G y`` is run either naively (the controller state is its
own unsaturated output, so it winds up at a valve bound) or in the observer
form of eqs (28)-(31) (Astrom-Wittenmark anti-windup)::

    A_o v = H r - G y + (A_o - F) u,     u = sat(v)

python-control gives the loop analysis (poles, margins) at frozen
estimates. Polynomials in z^-1, leading coefficient first; opening in %,
pressure in MPa, time in s.
"""

from __future__ import annotations

import math

import numpy as np

from molding.algorithms import kernels as SK
from molding.algorithms.controllers import solve_diophantine
from molding.utils import validation as chk

__all__ = [
    "rst_design",
    "pi_design",
    "RSTController",
    "closed_loop_tf",
    "loop_tf",
    "loop_analysis",
]


def rst_design(a1, b1, t1, observer_pole=None, integral=False):
    """Pole placement for ``y(k) + a1 y(k-1) = b1 u(k-1)`` (eq 12), optionally with an integrator.

    Solves ``F A + z^-1 B G = T A_o`` (eqs 23, 28) with ``T = 1 - t1 z^-1``
    and ``A_o = 1 - alpha_o z^-1`` (``A_o = 1`` if ``observer_pole`` is
    None). With ``integral=True``, ``F = (1 - z^-1) F'`` and the equation
    solved is ``F' [(1 - z^-1) A] + z^-1 B G = T A_o``. ``H = h A_o`` with
    ``h = T(1) / B(1)`` gives unit static gain from r to y for the design
    model; with the integrator, ``H(1) = G(1)`` so the static gain is 1 for
    *any* plant the loop stabilises (no offset under mismatch).

    Parameters
    ----------
    a1, b1 : float
        The design model (eq 12), ``b1 != 0``.
    t1 : float
        Desired closed-loop pole, in [0, 1).
    observer_pole : float, optional
        ``alpha_o`` of the observer polynomial, in [0, 1) (None: ``A_o = 1``).
    integral : bool, default False
        Put an integrator ``1 - z^-1`` in F.

    Returns
    -------
    f, g, h : numpy.ndarray
        Polynomials ``F`` (monic), ``G`` and ``H``.

    Examples
    --------
    >>> f, g, h = rst_design(-0.9, 0.05, 0.7)  # the paper's eq (26)
    >>> f.tolist(), g.round(6).tolist(), h.round(6).tolist()
    ([1.0], [4.0], [6.0])
    >>> f, g, h = rst_design(-0.9, 0.05, 0.7, integral=True)
    >>> f.tolist(), round(float(g.sum()), 6) == round(float(h.sum()), 6)
    ([1.0, -1.0], True)
    """
    a1 = chk.finite_scalar("a1", a1)
    b1 = chk.finite_scalar("b1", b1)
    t1 = chk.pole("t1", t1)
    if b1 == 0.0:
        raise ValueError("b1 must be non-zero (the model has no input gain)")
    a_o = (
        np.array([1.0])
        if observer_pole is None
        else np.array([1.0, -chk.pole("observer_pole", observer_pole)])
    )
    t = np.convolve([1.0, -t1], a_o)
    a = np.array([1.0, a1])
    if integral:
        fp, g = solve_diophantine(np.convolve(a, [1.0, -1.0]), [b1], t)
        f = np.convolve(fp, [1.0, -1.0])
    else:
        f, g = solve_diophantine(a, [b1], t)
    h = (1.0 - t1) / b1 * a_o
    return f, g, h


def pi_design(a1, b1, dt, pole):
    """Fixed-gain PI for the first-order model by pole placement (a double closed-loop pole).

    Tuning rule: with the plant ``b1 z^-1 / (1 + a1 z^-1)`` and the PI in
    velocity form ``u(k) = u(k-1) + Kp [e(k) - e(k-1)] + Ki dt e(k)``, the
    characteristic polynomial ``(z - 1)(z + a1) + b1 [(Kp + Ki dt) z - Kp]``
    is set to ``(z - pole)^2``: ``Kp = -(a1 + pole^2) / b1`` and
    ``Ki dt = (1 - 2 pole - a1) / b1 - Kp``. Choosing ``pole = t1`` gives the
    PI the STR's speed.

    Parameters
    ----------
    a1, b1 : float
        The design model (eq 12).
    dt : float
        Sampling interval (s).
    pole : float
        The double closed-loop pole, in [0, 1).

    Returns
    -------
    dict
        ``kp`` (% per MPa), ``ki`` (% per MPa s) and the RST polynomials
        ``f = [1, -1]``, ``g = h = [Kp + Ki dt, -Kp]`` (error feedback).

    Examples
    --------
    >>> d = pi_design(-0.9, 0.05, 0.02, 0.7)
    >>> round(d["kp"], 6), round(d["ki"], 6)
    (8.2, 90.0)
    """
    a1 = chk.finite_scalar("a1", a1)
    b1 = chk.finite_scalar("b1", b1)
    dt = chk.positive("dt", dt)
    pole = chk.pole("pole", pole)
    if b1 == 0.0:
        raise ValueError("b1 must be non-zero (the model has no input gain)")
    kp = -(a1 + pole**2) / b1
    ki_dt = (1.0 - 2.0 * pole - a1) / b1 - kp
    g = np.array([kp + ki_dt, -kp])
    return {
        "kp": float(kp),
        "ki": float(ki_dt / dt),
        "f": np.array([1.0, -1.0]),
        "g": g,
        "h": g.copy(),
    }


class RSTController:
    """Fixed-parameter controller ``F u = H r - G y`` with saturation (eq 31).

    Parameters
    ----------
    f, g, h : array_like
        Polynomials in z^-1 (``f`` monic).
    u_min, u_max : float
        Valve bounds (%), ``0 <= u_min < u_max <= 100``.
    observer : array_like, optional
        Monic ``A_o`` for the anti-windup (observer) form
        ``A_o v = H r - G y + (A_o - F) u``; None runs the naive form, whose
        state is its own unsaturated output ``v`` (it winds up).
    theta : array_like, optional
        The model the design used, reported as :attr:`theta` (for plots).

    Attributes
    ----------
    v : float
        Last preliminary output (%).
    theta : numpy.ndarray
    n_skipped : int
        Non-finite measurements (the last u was held).
    order : int
        Length of the longest polynomial (of the past kept).
    memory : numpy.ndarray
        The past r (MPa), y (MPa), u (%) and v (%), newest first (4 x order).

    Notes
    -----
    The arithmetic is :func:`molding.algorithms.kernels.rst_step`, compiled.

    Examples
    --------
    >>> f, g, h = rst_design(-0.9, 0.05, 0.7, integral=True)
    >>> c = RSTController(f, g, h, 0.0, 100.0)
    >>> round(c.step(1.0, 0.0), 6)  # h0 r - g0 y on the first sample
    6.0
    """

    def __init__(self, f, g, h, u_min, u_max, observer=None, theta=None):
        self.f = chk.polynomial("f", f, monic=True)
        self.g = chk.polynomial("g", g)
        self.h = chk.polynomial("h", h)
        self.u_min, self.u_max = chk.valve_bounds(u_min, u_max)
        self.observer = (
            None if observer is None else chk.polynomial("observer", observer, monic=True)
        )
        if self.observer is not None and np.any(np.abs(np.roots(self.observer)) >= 1):
            raise ValueError("observer must have its roots inside the unit circle (|z| < 1)")
        self.theta = np.full(2, np.nan) if theta is None else chk.finite_array("theta", theta)
        self.rls = None
        self.order = max(
            len(self.f), len(self.g), len(self.h), 0 if observer is None else len(self.observer)
        )
        ao = np.zeros(0) if self.observer is None else self.observer
        diff = np.zeros(max(len(ao), len(self.f)))
        diff[: len(ao)] += ao
        diff[: len(self.f)] -= self.f
        self.difference = diff  # A_o - F, padded (the observer form's u coefficients)
        self.reset()

    def reset(self):
        """Forget all past samples."""
        self.memory = np.zeros((4, self.order))  # past r, y, u, v, newest first
        self._mem = np.zeros(SK.N_RST_MEM)
        self._mem[SK.RST_V] = np.nan

    @property
    def v(self):
        """Last preliminary output (%), before the saturation."""
        return float(self._mem[SK.RST_V])

    @property
    def n_skipped(self):
        """Non-finite measurements so far (the output was held at each)."""
        return int(self._mem[SK.RST_SKIPPED])

    def kernel_polynomials(self):
        """The polynomials as :func:`molding.algorithms.kernels.rst_step` takes them.

        Returns
        -------
        tuple of numpy.ndarray
            ``(F, G, H, A_o, A_o - F)``; ``A_o`` empty for the naive form.
        """
        ao = np.zeros(0) if self.observer is None else self.observer
        return self.f, self.g, self.h, ao, self.difference

    def step(self, r, y, u_manual=None):
        """Advance one sample.

        ``u_manual`` overrides the output (bumpless: the controller state follows it). A
        non-finite ``y`` holds the last u.

        Parameters
        ----------
        r : float
            Set-point (MPa).
        y : float
            Measurement (MPa).
        u_manual : float, optional
            Manual valve opening (0-100 %).

        Returns
        -------
        float
            The valve opening ``u`` (%).

        Raises
        ------
        ValueError
            If the preliminary output is not finite outside manual.
        """
        r, y, u_manual = chk.step_inputs(r, y, u_manual)
        uk = SK.rst_step(
            *self.kernel_polynomials(), self.memory, self._mem, r, y,
            math.nan if u_manual is None else u_manual, self.u_min, self.u_max,
        )  # fmt: skip
        if self._mem[SK.RST_STATUS] == SK.STEP_BAD_OUTPUT:
            raise ValueError("v must be finite")
        return float(uk)


def _tf(num, den, dt):
    """Transfer function of ``num(z^-1) / den(z^-1)`` (both padded to one length)."""
    n = max(len(num), len(den))
    pad = lambda p: np.concatenate([p, np.zeros(n - len(p))])  # noqa: E731
    import control  # here: python-control costs half a second to import

    return control.TransferFunction(pad(np.asarray(num, float)), pad(np.asarray(den, float)), dt)


def loop_tf(a, b, f, g, dt):
    """Loop transfer ``L = z^-1 B G / (A F)`` of plant ``(A, B)`` and controller ``(F, G)``.

    Parameters
    ----------
    a, b, f, g : array_like
        Polynomials in z^-1, as :func:`closed_loop_tf`.
    dt : float
        Sampling interval (s).

    Returns
    -------
    control.TransferFunction
        Discrete-time, in z.
    """
    return _tf(np.convolve(np.concatenate([[0.0], b]), g), np.convolve(a, f), dt)


def closed_loop_tf(a, b, f, g, h, dt):
    """Closed loop from r to y: ``z^-1 B H / (A F + z^-1 B G)`` (eq 22, without saturation).

    Parameters
    ----------
    a, b : array_like
        Plant polynomials in z^-1 (``A`` monic, ``B`` from b1).
    f, g, h : array_like
        Controller polynomials ``F``, ``G``, ``H`` (eq 21).
    dt : float
        Sampling interval (s).

    Returns
    -------
    control.TransferFunction
        Discrete-time, in z.
    """
    zb = np.concatenate([[0.0], b])
    af = np.convolve(a, f)
    bg = np.convolve(zb, g)
    n = max(len(af), len(bg))
    den = np.zeros(n)
    den[: len(af)] += af
    den[: len(bg)] += bg
    return _tf(np.convolve(zb, h), den, dt)


def _margins(a, b, f, g, dt, n=20000):
    """Gain margin, phase margin (deg) and delay margin (s) of L = z^-1 B G / (A F).

    Evaluated on a log grid up to the Nyquist frequency (so a loop integrator
    at z = 1 needs no special case); ``inf`` where there is no crossing.
    """
    w = np.geomspace(1e-3, math.pi / dt, n)
    zi = np.exp(-1j * w * dt)  # z^-1 on the unit circle
    ev = lambda p: np.polyval(np.asarray(p, float)[::-1], zi)  # noqa: E731
    loop = zi * ev(b) * ev(g) / (ev(a) * ev(f))
    mag, phase = np.abs(loop), np.unwrap(np.angle(loop))
    gm = pm = delay = math.inf
    cross = np.flatnonzero((mag[:-1] - 1.0) * (mag[1:] - 1.0) <= 0)
    if cross.size:
        i = cross[0]
        pm = float(np.degrees(phase[i]) + 180.0) % 360.0
        delay = math.radians(pm) / w[i]
    k = np.floor((phase + np.pi) / (2 * np.pi))  # phase crossings of -180 deg (mod 360)
    pc = np.flatnonzero(np.diff(k) != 0)
    if pc.size:
        gm = float(1.0 / mag[pc[0]])
    return gm, pm, delay


def loop_analysis(a, b, f, g, h, dt):
    """Closed-loop poles and static gain (python-control) and stability margins of the loop.

    Parameters
    ----------
    a, b : array_like
        The plant ``A`` (monic) and ``B`` in z^-1 (``y(k) = z^-1 B/A u(k)``).
    f, g, h : array_like
        The controller polynomials ``F u = H r - G y``.
    dt : float
        Sampling interval (s).

    Returns
    -------
    dict
        ``{"poles", "stable", "dc_gain", "gain_margin", "phase_margin_deg",
        "delay_margin_s"}``; margins are ``inf`` where the loop never crosses.
    """
    cl = closed_loop_tf(a, b, f, g, h, dt)
    poles = cl.poles()
    gm, pm, delay = _margins(a, b, f, g, dt)
    return {
        "poles": poles,
        "stable": bool(np.all(np.abs(poles) < 1.0)),
        "dc_gain": float(np.real(cl.dcgain())),
        "gain_margin": gm,
        "phase_margin_deg": pm,
        "delay_margin_s": delay,
    }
