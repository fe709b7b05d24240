"""Argument checks shared by the whole package.

Every check raises :class:`ValueError` (or :class:`TypeError` for a wrong
type) whose message names the parameter and the accepted range, so that bad
input never turns silently into NaN further down.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

#: Types converted without the general checks (the per-sample hot path).
PLAIN_REALS = (float, int, np.float64)


def finite_scalar(name: str, value) -> float:
    """Return ``value`` as a finite float or raise ``ValueError``."""
    if type(value) in PLAIN_REALS:
        x = float(value)
        if math.isfinite(x):
            return x
        raise ValueError(f"{name} must be finite, got {x}")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.ndarray)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 0:
        raise ValueError(f"{name} must be a scalar, got shape {arr.shape}")
    x = float(arr)
    if not np.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


def positive(name: str, value) -> float:
    """A finite scalar > 0 (time constants, sampling intervals)."""
    x = finite_scalar(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {x}")
    return x


def in_range(
    name: str, value, low: float, high: float, *, low_open=False, high_open=False
) -> float:
    """A finite scalar in the interval from ``low`` to ``high``.

    The interval is closed unless ``low_open`` / ``high_open`` say otherwise.
    """
    x = finite_scalar(name, value)
    ok_low = x > low if low_open else x >= low
    ok_high = x < high if high_open else x <= high
    if not (ok_low and ok_high):
        lb = "(" if low_open else "["
        hb = ")" if high_open else "]"
        raise ValueError(f"{name} must be in {lb}{low}, {high}{hb}, got {x}")
    return x


def forgetting_factor(value) -> float:
    """A forgetting factor lambda in (0, 1] (eq 18)."""
    return in_range("forgetting", value, 0.0, 1.0, low_open=True)


def pole(name: str, value) -> float:
    """A real discrete pole in [0, 1) such as t1 (eq 25) or alpha_o (eq 29)."""
    return in_range(name, value, 0.0, 1.0, high_open=True)


def valve_bounds(u_min, u_max) -> tuple[float, float]:
    """Valve bounds in % with 0 <= u_min < u_max <= 100 (eq 31)."""
    lo = in_range("u_min", u_min, 0.0, 100.0)
    hi = in_range("u_max", u_max, 0.0, 100.0)
    if lo >= hi:
        raise ValueError(f"u_min must be < u_max (both in 0-100 %), got u_min={lo}, u_max={hi}")
    return lo, hi


def nonneg_int(name: str, value, minimum: int = 0) -> int:
    """An integer >= ``minimum`` (model orders, counts)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value}")
    return int(value)


def finite_array(name: str, value, *, ndim: int = 1, min_len: int = 0) -> np.ndarray:
    """A finite float array of the given number of dimensions."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers") from exc
    if arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {arr.shape}")
    if ndim >= 1 and arr.shape[0] < min_len:
        raise ValueError(f"{name} must have at least {min_len} element(s), got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite values")
    return arr


def polynomial(name: str, value, *, monic: bool = False) -> np.ndarray:
    """A polynomial in z^-1, leading coefficient first (finite, non-empty; a scalar is degree 0)."""
    arr = finite_array(name, np.atleast_1d(value), min_len=1)
    if monic and arr[0] != 1.0:
        raise ValueError(f"{name} must be monic (leading coefficient 1), got {arr[0]}")
    return arr


def same_length(**arrays) -> int:
    """Check that all arrays have the same length and return it."""
    lengths = {k: len(v) for k, v in arrays.items()}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{k}={n}" for k, n in lengths.items())
        raise ValueError(f"array lengths must match: {desc}")
    return next(iter(lengths.values()))


def step_inputs(r, y, u_manual):
    """A controller step's inputs: finite set-point ``r`` (MPa), ``y`` as float (may be NaN:
    a missing measurement) and ``u_manual`` in [0, 100] % or None."""
    r = finite_scalar("r", r)
    if u_manual is not None:
        u_manual = in_range("u_manual", u_manual, 0.0, 100.0)
    return r, float(y), u_manual
