"""Holding a figure spec (:mod:`rotequil_logs.report.plotly_json`) to plotly's own figure of it."""

from __future__ import annotations

import base64
import json
from collections.abc import Mapping
from typing import Any

import numpy as np

from rotequil_logs.report.page import figure_data
from rotequil_logs.report.plotly_json import page_figure, plotly_figure


def canonical(figure: Mapping[str, Any]) -> Any:
    """A figure's data with NaN and infinities as strings, so that equal means equal (NaN != NaN as floats)."""
    return json.loads(json.dumps(figure), parse_constant=str)


def assert_same_as_plotly(spec: Mapping[str, Any]) -> dict[str, Any]:
    """``page_figure(spec)`` is what plotly's validated ``Figure`` of the spec serialises to; returns it.

    plotly rejects a property it does not know and rewrites one not in its
    canonical form (a title as a string, a flat ``line_dash``), so equal JSON
    means the spec is exactly what plotly would have drawn.
    """
    fast = page_figure(spec)
    reference = figure_data(plotly_figure(spec))
    assert canonical(fast) == canonical(reference)
    return fast


def array_values(value: Any) -> np.ndarray:
    """A trace's data array as numbers, whether plotly wrote it as a typed array (plotly >= 6) or a list."""
    if isinstance(value, Mapping):
        return np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
    return np.asarray(value, dtype=np.float64)
