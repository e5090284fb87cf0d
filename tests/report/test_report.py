"""The campaign report's HTML without a browser: numbers, escaping, size."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from rotequil_logs.report import render_report, report_page_data, write_report
from tests.report.plotly_reference import array_values
from tests.report.synth import HOSTILE, report_data


def _page_data(html: str) -> dict[str, object]:
    m = re.search(r'<script type="application/json" id="page-data">(.*?)</script>', html, flags=re.DOTALL)
    assert m is not None
    data: dict[str, object] = json.loads(m.group(1))
    return data


def _markup(html: str) -> str:
    """The page without its script blocks (what the browser parses as HTML)."""
    return re.sub(r"<script[^>]*>.*?</script>", "", html, flags=re.DOTALL)


def test_page_data_carries_the_campaign_numbers() -> None:
    data = report_data()
    html = render_report(data)
    doc = _page_data(html)
    assert doc["campaign"] == json.loads(json.dumps(data.campaign.to_dict()))
    assert doc == json.loads(json.dumps(report_page_data(data)))
    row = data.campaign.rows[1]
    assert f"{row.static_power_w:.2f} ± {row.static_std_w:.2f}" in html
    assert f"{row.saving_pct:.2f}" in html


def test_every_string_from_input_is_escaped() -> None:
    data = report_data(flight_names=(HOSTILE,))
    html = render_report(data)
    markup = _markup(html)
    assert "<img" not in markup
    assert "&lt;img src=x onerror=" in markup
    # inside the data blocks no string can close the block
    for block in re.findall(r'<script type="application/json"[^>]*>(.*?)</script>', html, flags=re.DOTALL):
        assert "<" not in block


def test_provenance_lists_inputs_hashes_calibrations_and_every_warning() -> None:
    data = report_data()
    html = render_report(data)
    for src in data.inputs():
        assert src.path in html and src.sha256 in html
    for _where, text in data.all_warnings():
        assert text in html
    assert "window shrunk to 18 s" in html  # a window's own warning
    assert "fit uses only 6 plateaus" in html  # a calibration's
    assert "the file is cut at byte 1024" in html  # a failed flight
    assert "rotequil-logs 0.1.0" in html


def test_ten_long_flights_stay_under_8_mb(tmp_path: Path) -> None:
    # ten flights of two vehicles, seven signals each, 5 minutes at 250 Hz = 75 000 samples per trace
    data = report_data(n_pairs=5, rate_hz=250.0, duration_s=300.0)
    assert len(data.flights) == 10
    samples = sum(t.t_s.size for f in data.flights for v in f.vehicles for t in v.traces.values())
    assert samples == 10 * 2 * 7 * 75_000
    path = write_report(data, tmp_path / "big.html")
    size = path.stat().st_size
    assert size < 8_000_000, size
    # display is downsampled, but the spike each power trace has survives
    html = path.read_text(encoding="utf-8")
    block = re.search(r'data-figure="flight-0">(.*?)</script>', html, flags=re.DOTALL)
    assert block is not None
    fig = json.loads(block.group(1))
    power = fig["data"][0]["y"]
    values = array_values(power)
    full = data.flights[0].vehicles[0].traces["power_w"].values
    assert values.size < 2000 < full.size
    assert float(values.max()) == pytest.approx(float(full.max()), rel=1e-6)
