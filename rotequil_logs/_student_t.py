"""Student's t distribution without scipy: its upper tail and quantile for real degrees of freedom.

The windows' confidence intervals need the t quantile at non-integer degrees of freedom
(``n_eff − 1``), and importing ``scipy.special`` for it cost 0.26–0.45 s of every ``ingest``.
Here, in plain :mod:`math`:

* :func:`t_sf` is the upper tail ``P(T > t)`` through the regularised incomplete beta function,
  ``P(T > t) = I_x(ν/2, 1/2) / 2`` with ``x = ν / (ν + t²)`` for ``t ≥ 0`` (and
  ``P(|T| < t) = I_{1−x}(1/2, ν/2)``, used near the centre), the incomplete beta by its continued
  fraction evaluated with the modified Lentz method (Numerical Recipes, 3rd ed., §6.4), on
  whichever side of ``(a + 1) / (a + b + 2)`` it converges. The log of its prefactor uses a
  Stirling-series difference of log-gamma values for large ν, where
  ``lgamma(ν/2) − lgamma(ν/2 + 1/2)`` alone would lose eight digits at ν = 10⁷.
* :func:`t_ppf` is the quantile: Hill's (1970) approximation (ACM Algorithm 396, as in R's
  ``qt``) as a start, then safeguarded Newton steps on the tail (or, for ``p`` near 1/2, on the
  central probability), to about 1e-13 relative against ``scipy.special.stdtrit``. Above
  ν = 10⁴ it is Fisher's expansion in 1/ν around the normal quantile (Abramowitz & Stegun
  26.7.5), whose first omitted term is below 1e-16 there. ν = 1 (Cauchy) and ν = 2 have closed
  forms.

Both accept ν ≥ 1, which is where the callers clamp it. Every Student-t number of the tool
comes from here: the windows' intervals (``ingest``), the campaign comparison and fits, the
report, the calibration fit's outlier and curvature tests and its pages' fit bands, so that
``ingest``, ``run``, ``report`` and ``calibrate`` import no scipy (``scipy.special`` alone took
0.12–0.25 s of every ``run``, ``scipy.stats`` about 0.25 s of every ``calibrate``).

Examples
--------
>>> round(t_ppf(0.975, 10.0), 12)
2.228138851986
>>> round(t_ppf(0.975, 1e7), 12)  # the normal quantile is 1.959963984540
1.959964221767
>>> round(t_sf(2.228138851986274, 10.0), 14)
0.025
"""

from __future__ import annotations

import math

__all__ = ["MIN_DOF", "t_ppf", "t_sf"]

MIN_DOF = 1.0
"""Smallest degrees of freedom accepted."""

_EPS = 1e-16
_TINY = 1e-300
_MAX_TERMS = 100_000
# above this ν the quantile comes from Fisher's expansion: through x = ν / (ν + t²), which rounds
# near 1, the incomplete beta loses about ν·ε/2 relative precision
_LARGE_DOF = 1e4
# Stirling series of ln Γ(x) − [(x − 1/2) ln x − x + ln √(2π)]: B_2k / (2k (2k − 1)), k = 1..7
_STIRLING = (
    1.0 / 12.0,
    -1.0 / 360.0,
    1.0 / 1260.0,
    -1.0 / 1680.0,
    1.0 / 1188.0,
    -691.0 / 360360.0,
    1.0 / 156.0,
)


def _stirling_rest(x: float) -> float:
    # the remainder of ln Γ(x) after Stirling's leading terms; x ≥ 10 keeps the truncation < 1e-17
    inv2 = 1.0 / (x * x)
    acc = 0.0
    for coef in reversed(_STIRLING):
        acc = acc * inv2 + coef
    return acc / x


def _log_beta(a: float, b: float) -> float:
    """ln B(a, b) for a, b > 0, without the cancellation of ln Γ differences when one is large."""
    small, big = (a, b) if a <= b else (b, a)
    if big < 10.0:
        return math.lgamma(a) + math.lgamma(b) - math.lgamma(a + b)
    # ln Γ(big) − ln Γ(big + small) = −(big − ½) ln(1 + small/big) − small ln(big + small) + small + Δ
    diff = (
        -(big - 0.5) * math.log1p(small / big)
        - small * math.log(big + small)
        + small
        + _stirling_rest(big)
        - _stirling_rest(big + small)
    )
    if small < 10.0:
        return math.lgamma(small) + diff
    return (
        (small - 0.5) * math.log(small) - small + 0.5 * math.log(2.0 * math.pi) + _stirling_rest(small) + diff
    )


def _beta_cf(a: float, b: float, x: float) -> float:
    # the continued fraction of I_x(a, b) (Numerical Recipes §6.4, modified Lentz)
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c = 1.0
    d = 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > _TINY else _TINY)
    h = d
    for m in range(1, _MAX_TERMS + 1):
        m2 = 2.0 * m
        num = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + num * d
        d = 1.0 / (d if abs(d) > _TINY else _TINY)
        c = 1.0 + num / c
        c = c if abs(c) > _TINY else _TINY
        h *= d * c
        num = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + num * d
        d = 1.0 / (d if abs(d) > _TINY else _TINY)
        c = 1.0 + num / c
        c = c if abs(c) > _TINY else _TINY
        step = d * c
        h *= step
        if abs(step - 1.0) < _EPS:
            return h
    raise ArithmeticError(f"incomplete beta continued fraction did not converge (a={a}, b={b}, x={x})")


def _tail_and_centre(t: float, dof: float) -> tuple[float, float]:
    """``(P(T > t), P(0 < T < t))`` for ``t ≥ 0``; the one of the pair that is below 1/4 has full relative precision."""
    if t == 0.0:
        return 0.5, 0.0
    if math.isinf(t):
        return 0.0, 0.5
    t2 = t * t
    a, b = 0.5 * dof, 0.5
    # x = ν / (ν + t²), y = 1 − x = t² / (ν + t²), each computed without the other's rounding
    if t2 < dof:
        log_x = -math.log1p(t2 / dof)
        log_y = math.log(t2) - math.log(dof + t2)
    else:
        log_x = math.log(dof) - math.log(dof + t2)
        log_y = -math.log1p(dof / t2)
    x, y = math.exp(log_x), math.exp(log_y)
    front = math.exp(a * log_x + b * log_y - _log_beta(a, b))
    if x < (a + 1.0) / (a + b + 2.0):
        i_x = front * _beta_cf(a, b, x) / a  # I_x(ν/2, 1/2) = 2 P(T > t)
        return 0.5 * i_x, 0.5 * (1.0 - i_x)
    i_y = front * _beta_cf(b, a, y) / b  # I_y(1/2, ν/2) = P(|T| < t)
    return 0.5 * (1.0 - i_y), 0.5 * i_y


def _check_dof(dof: float) -> None:
    if not dof >= MIN_DOF or math.isinf(dof):
        raise ValueError(f"degrees of freedom must be finite and at least {MIN_DOF}; got {dof}")


def t_sf(t: float, dof: float) -> float:
    """Upper tail ``P(T > t)`` of Student's t with ``dof`` degrees of freedom.

    Parameters
    ----------
    t : float
        The point (any real; NaN gives NaN).
    dof : float
        Degrees of freedom, ν ≥ :data:`MIN_DOF`, not necessarily an integer.

    Returns
    -------
    float
        The probability: within about 1e-13 relative of ``scipy.special.stdtr`` in both tails for
        ν ≤ 10⁴; above that about ν·1e-16 relative (``x = ν / (ν + t²)`` rounds near 1), which is
        why :func:`t_ppf` switches to Fisher's expansion there.

    Raises
    ------
    ValueError
        When ``dof`` is below :data:`MIN_DOF` or not finite.
    """
    _check_dof(dof)
    if math.isnan(t):
        return math.nan
    tail, centre = _tail_and_centre(abs(t), dof)
    return tail if t >= 0.0 else 0.5 + centre


def _log_pdf(t: float, dof: float) -> float:
    return -0.5 * (dof + 1.0) * math.log1p(t * t / dof) - 0.5 * math.log(dof) - _log_beta(0.5 * dof, 0.5)


def _normal_quantile(p: float) -> float:
    # Acklam's rational approximation (relative error < 1.2e-9), enough for a starting value
    a = (
        -39.69683028665376,
        220.9460984245205,
        -275.9285104469687,
        138.3577518672690,
        -30.66479806614716,
        2.506628277459239,
    )
    b = (-54.47609879822406, 161.5858368580409, -155.6989798598866, 66.80131188771972, -13.28068155288572)
    c = (
        -0.007784894002430293,
        -0.3223964580411365,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    )
    d = (0.007784695709041462, 0.3224671290700398, 2.445134137142996, 3.754408661907416)
    if p < 0.02425:
        q = math.sqrt(-2.0 * math.log(p))
        num = ((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]
        return num / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    if p > 1.0 - 0.02425:
        return -_normal_quantile(1.0 - p)
    q = p - 0.5
    r = q * q
    num = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
    return num / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)


def _hill_start(tail: float, dof: float) -> float:
    # Hill (1970), ACM Algorithm 396, for the upper-tail probability ``tail`` ≤ 1/2; returns t ≥ 0
    two_sided = 2.0 * tail
    a = 1.0 / (dof - 0.5)
    b = 48.0 / (a * a)
    c = ((20700.0 * a / b - 98.0) * a - 16.0) * a + 96.36
    d = ((94.5 / (b + c) - 3.0) / b + 1.0) * math.sqrt(a * math.pi / 2.0) * dof
    y = (d * two_sided) ** (2.0 / dof)
    if y > 0.05 + a:
        x = _normal_quantile(0.5 * two_sided)
        y = x * x
        if dof < 5.0:
            c += 0.3 * (dof - 4.5) * (x + 0.6)
        c = (((0.05 * d * x - 5.0) * x - 7.0) * x - 2.0) * x + b + c
        y = (((((0.4 * y + 6.3) * y + 36.0) * y + 94.5) / c - y - 3.0) / b + 1.0) * x
        y = math.expm1(a * y * y)
    else:
        y = (
            (1.0 / (((dof + 6.0) / (dof * y) - 0.089 * d - 0.822) * (dof + 2.0) * 3.0) + 0.5 / (dof + 4.0))
            * y
            - 1.0
        ) * (dof + 1.0) / (dof + 2.0) + 1.0 / y
    return math.sqrt(dof * y) if y > 0.0 else 0.0


def _normal_upper_quantile(tail: float) -> float:
    # the z ≥ 0 with P(Z > z) = tail ≤ 1/2: Acklam's start and two Halley steps on erfc
    z = -_normal_quantile(tail)
    for _ in range(2):
        err = 0.5 * math.erfc(z / math.sqrt(2.0)) - tail
        u = -err * math.sqrt(2.0 * math.pi) * math.exp(0.5 * z * z)
        z -= u / (1.0 + 0.5 * z * u)
    return z


def _fisher_quantile(tail: float, dof: float) -> float:
    # Fisher's expansion of the t quantile in powers of 1/ν (Abramowitz & Stegun 26.7.5); at
    # ν ≥ _LARGE_DOF the first omitted term (~27 z¹¹ / 368640 ν⁵) is about 1e-16 relative for
    # tail ≥ 1e-10 (z ≤ 6.4), and still about 1e-11 at tail 1e-100
    z = _normal_upper_quantile(tail)
    z2 = z * z
    g1 = (z2 + 1.0) * z / 4.0
    g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0
    g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0
    g4 = ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) * z / 92160.0
    inv = 1.0 / dof
    return z + inv * (g1 + inv * (g2 + inv * (g3 + inv * g4)))


def _upper_quantile(tail: float, dof: float) -> float:
    """The t ≥ 0 with ``P(T > t) = tail``, for 0 < tail ≤ 1/2."""
    if tail == 0.5:
        return 0.0
    if dof >= _LARGE_DOF:
        return _fisher_quantile(tail, dof)
    if dof == 1.0:
        return math.tan(math.pi * (0.5 - tail)) if tail > 0.25 else 1.0 / math.tan(math.pi * tail)
    if dof == 2.0:
        return (1.0 - 2.0 * tail) / math.sqrt(2.0 * tail * (1.0 - tail))
    central = tail > 0.25
    target = 0.5 - tail if central else tail  # exact: Sterbenz for tail in (1/4, 1/2]
    t = _hill_start(tail, dof)
    lo, hi = 0.0, math.inf  # bracket of the root
    for _ in range(100):
        sf, centre = _tail_and_centre(t, dof)
        # residual r(t), increasing in t
        r = (centre - target) if central else (target - sf)
        if r == 0.0:
            return t
        if r < 0.0:
            lo = t
        else:
            hi = t
        pdf = math.exp(_log_pdf(t, dof))
        new = t - r / pdf if pdf > 0.0 else math.nan
        if not lo < new < hi:  # Newton left the bracket: bisect (geometrically when unbounded)
            new = 2.0 * t + 1.0 if math.isinf(hi) else (0.5 * (lo + hi) if lo > 0.0 else 0.5 * hi)
        if abs(new - t) <= 2e-15 * abs(new):
            return new
        t = new
    return t


def t_ppf(p: float, dof: float) -> float:
    """Quantile of Student's t: the ``t`` with ``P(T ≤ t) = p``.

    Parameters
    ----------
    p : float
        Probability in (0, 1); 0 and 1 give ∓inf, anything else outside gives NaN.
    dof : float
        Degrees of freedom, ν ≥ :data:`MIN_DOF`, not necessarily an integer.

    Returns
    -------
    float
        The quantile, within about 1e-13 relative of ``scipy.special.stdtrit(dof, p)``.

    Raises
    ------
    ValueError
        When ``dof`` is below :data:`MIN_DOF` or not finite.
    """
    _check_dof(dof)
    if not 0.0 <= p <= 1.0:
        return math.nan
    if p == 0.0:
        return -math.inf
    if p == 1.0:
        return math.inf
    if p < 0.5:
        return -_upper_quantile(p, dof)
    return _upper_quantile(1.0 - p, dof)  # 1 − p is exact for p ≥ 1/2
