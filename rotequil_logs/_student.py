"""Student's t quantile and survival function without importing :mod:`scipy.stats`.

``scipy.stats.t.ppf(q, dof)`` is ``scipy.special.stdtrit(dof, q)`` for
0 < q < 1 and ``scipy.stats.t.sf(x, dof)`` is ``scipy.special.stdtr(dof, -x)``
(scipy's own ``t`` distribution calls them; the values are the same bit for
bit). :mod:`scipy.special` imports in about half the time of
:mod:`scipy.stats`, which parses every distribution's docstring at import
(0.4-1.4 s on a loaded machine): more than a whole sample flight takes.

Used by ``run``, ``report`` and ``calibrate``, which import scipy anyway and whose
numbers stay scipy's bit for bit (any ν > 0, ν = inf included). ``ingest``'s window
CIs use :mod:`rotequil_logs._student_t` instead, in plain :mod:`math` (ν ≥ 1, within
1e-13 of scipy), so that ``ingest`` imports no scipy at all.
"""

from __future__ import annotations

__all__ = ["t_ppf", "t_sf"]


def t_ppf(q: float, dof: float) -> float:
    """The ``q`` quantile of Student's t with ``dof`` degrees of freedom (0 < q < 1).

    Examples
    --------
    >>> round(t_ppf(0.975, 10), 6)
    2.228139
    """
    from scipy import special

    return float(special.stdtrit(dof, q))


def t_sf(x: float, dof: float) -> float:
    """P(T > x) for Student's t with ``dof`` degrees of freedom.

    Examples
    --------
    >>> round(t_sf(2.228139, 10), 4)
    0.025
    """
    from scipy import special

    return float(special.stdtr(dof, -x))
