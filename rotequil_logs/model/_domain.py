"""Domain checks shared by the model functions: one clear sentence per bad input."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import ModelDomainError

FloatArray = npt.NDArray[np.float64]

#: Standard gravity used by the paper (m/s^2).
STANDARD_GRAVITY_M_S2 = 9.81


def _fmt(value: float) -> str:
    return f"{value:g}"


def as_float_array(name: str, value: npt.ArrayLike) -> FloatArray:
    """Return ``value`` as a float64 array, or raise :class:`ModelDomainError` naming ``name``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ModelDomainError(f"{name} must be a number or an array of numbers; got {value!r}") from err
    bad = ~np.isfinite(arr)
    if np.any(bad):
        raise ModelDomainError(f"{name} must be finite; got {_fmt(float(arr[bad].flat[0]))}")
    return arr


def check_range(
    name: str,
    value: npt.ArrayLike,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
    what: str = "",
) -> FloatArray:
    """Check that every element of ``value`` lies in the interval; return it as a float array.

    The message names the parameter, the first offending value and the valid range, e.g.
    ``beta_deg must be in [0, 90) deg (tether angle from vertical); got 95``.
    """
    arr = as_float_array(name, value)
    ok = np.ones(arr.shape, dtype=bool)
    if low is not None:
        ok &= arr > low if low_open else arr >= low
    if high is not None:
        ok &= arr < high if high_open else arr <= high
    if not np.all(ok):
        first = float(arr[~ok].flat[0])
        lo = "(-inf" if low is None else ("(" if low_open else "[") + _fmt(low)
        hi = "inf)" if high is None else _fmt(high) + (")" if high_open else "]")
        suffix = f" {unit}" if unit else ""
        about = f" ({what})" if what else ""
        raise ModelDomainError(f"{name} must be in {lo}, {hi}{suffix}{about}; got {_fmt(first)}")
    return arr


def check_beta_deg(beta_deg: npt.ArrayLike) -> FloatArray:
    """Tether angle from vertical: 0 <= beta < 90 degrees."""
    return check_range(
        "beta_deg",
        beta_deg,
        low=0.0,
        high=90.0,
        high_open=True,
        unit="deg",
        what="tether angle from vertical",
    )


def check_omega(omega_rad_s: npt.ArrayLike) -> FloatArray:
    """Formation rate: omega >= 0 rad/s."""
    return check_range("omega_rad_s", omega_rad_s, low=0.0, unit="rad/s", what="formation rate")


def check_positive(name: str, value: npt.ArrayLike, *, unit: str = "") -> FloatArray:
    """Strictly positive quantity (mass, length, density, ...)."""
    return check_range(name, value, low=0.0, low_open=True, unit=unit)


def check_non_negative(name: str, value: npt.ArrayLike, *, unit: str = "") -> FloatArray:
    """Quantity that may be zero but not negative (speed, drag coefficient, ...)."""
    return check_range(name, value, low=0.0, unit=unit)


def check_rotors(rotors: npt.ArrayLike) -> FloatArray:
    """Number of rotors per vehicle: a whole number >= 1."""
    arr = check_range("rotors", rotors, low=1.0, what="rotors per vehicle")
    fractional = arr != np.round(arr)
    if np.any(fractional):
        raise ModelDomainError(
            f"rotors must be a whole number >= 1; got {_fmt(float(arr[fractional].flat[0]))}"
        )
    return arr
