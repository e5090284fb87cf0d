"""The page layer: escaping, the script policy, downsampling that keeps peaks."""

from __future__ import annotations

import base64
import hashlib
import json
import re
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotequil_logs.report.downsample import minmax_downsample, minmax_indices
from rotequil_logs.report.page import PageFigure, json_for_script, plotly_text, render_page, render_page_bytes


def test_json_for_script_cannot_close_its_block_and_reads_back_unchanged() -> None:
    value = {
        "name": "</script><script>alert(1)</script>",
        "amp": "a & b",
        "sep": "x\u2028y",
        "nan": float("nan"),
    }
    text = str(json_for_script(value))
    assert "<" not in text and ">" not in text and "&" not in text and "\u2028" not in text
    assert json.loads(text) == {**value, "nan": None}


def test_plotly_text_shows_markup_literally() -> None:
    assert plotly_text("<b>quad1</b> & co") == "&lt;b&gt;quad1&lt;/b&gt; &amp; co"


def _scripts(page: str) -> list[str]:
    return re.findall(r"<script>(.*?)</script>", page, flags=re.DOTALL)


def test_policy_allows_exactly_the_page_scripts_and_no_network() -> None:
    fig = {"data": [{"type": "scatter", "x": [1, 2], "y": [3, 4], "name": "<i>x</i>"}], "layout": {}}
    figures = [PageFigure("power-vs-beta", fig), PageFigure("power-vs-omega", fig)]
    page = render_page("model.html.j2", title="<t>", figures=figures, system="s", model="m")
    policy = re.search(r'http-equiv="Content-Security-Policy" content="([^"]+)"', page)
    assert policy is not None
    csp = policy.group(1).replace("&#39;", "'")
    scripts = _scripts(page)
    assert len(scripts) == 2  # plotly.js and the boot script, once each
    hashes = re.findall(r"'sha256-([A-Za-z0-9+/=]+)'", csp)
    expected = [base64.b64encode(hashlib.sha256(s.encode()).digest()).decode() for s in scripts]
    assert hashes == expected
    assert "default-src 'none'" in csp and "connect-src 'none'" in csp
    assert "unsafe-inline" not in csp.split("script-src")[1].split(";")[0]
    assert "<title>&lt;t&gt;</title>" in page
    assert re.search(r"<script[^>]*\bsrc=", page) is None


def test_the_page_inlines_plotlys_own_bundle_once_as_utf8_bytes() -> None:
    """The bytes the commands write: plotly's bundle put in as shipped, the rest of the page around it."""
    from plotly.offline import get_plotlyjs

    fig = {"data": [{"type": "scatter", "x": [1, 2], "y": [3, 4]}], "layout": {"title": {"text": "β ω η"}}}
    args: dict[str, Any] = {
        "title": "β = 45°",
        "figures": [PageFigure("power-vs-beta", fig), PageFigure("power-vs-omega", fig)],
        "system": "s",
        "model": "m",
    }
    raw = render_page_bytes("model.html.j2", **args)
    bundle = get_plotlyjs().encode("utf-8")
    assert raw.count(bundle) == 1 and raw.index(bundle) > 0
    page = raw.decode("utf-8")
    assert page == render_page("model.html.j2", **args)
    assert _scripts(page)[0] == get_plotlyjs()
    assert "plotly-js-" not in page  # the placeholder is gone
    assert "<title>β = 45°</title>" in page


def test_figure_ids_are_checked() -> None:
    with pytest.raises(ValueError, match="div id"):
        PageFigure('x" onload="1', {})
    fig: dict[str, Any] = {"data": [], "layout": {}}
    with pytest.raises(ValueError, match="unique"):
        render_page(
            "model.html.j2", title="t", figures=[PageFigure("power-vs-beta", fig)] * 2, system="", model=""
        )


def test_downsample_keeps_every_peak_of_a_long_trace() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(200_000) / 250.0
    y = rng.normal(size=t.size)
    y[123_457] = 50.0
    y[7] = -40.0
    td, yd = minmax_downsample(t, y, 1000)
    assert td.size <= 1000 and td.dtype == np.float32
    assert float(yd.max()) == 50.0 and float(yd.min()) == -40.0
    assert np.all(np.diff(td) > 0)
    assert td[0] == t[0] and td[-1] == np.float32(t[-1])


def test_downsample_keeps_a_gap_a_gap() -> None:
    y = np.ones(10_000)
    y[5000:5100] = np.nan
    idx = minmax_indices(y, 100)
    assert np.isnan(y[idx]).any()


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=3000),
    st.integers(4, 400),
)
def test_downsample_property(values: list[float], max_points: int) -> None:
    y = np.array(values)
    idx = minmax_indices(y, max_points)
    assert idx.size <= max(max_points, 4) + 2 or y.size <= max_points
    assert np.all(np.diff(idx) > 0)
    assert idx[0] == 0 and idx[-1] == y.size - 1
    # every bucket's extremes survive, so the whole trace's do
    assert y[idx].max() == y.max() and y[idx].min() == y.min()
