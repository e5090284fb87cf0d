"""The campaign report in real headless Chromium, offline: drawn, readable, safe."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import pytest

from rotequil_logs.report import write_report
from tests.report.browser import check_report_page
from tests.report.conftest import OfflinePage
from tests.report.synth import HOSTILE, report_data

pytestmark = pytest.mark.browser


def test_report_draws_every_figure_offline_and_hostile_name_stays_text(
    tmp_path: Path, open_offline: Callable[[Path], OfflinePage]
) -> None:
    data = report_data(flight_names=(HOSTILE,))
    # a hostile vehicle name too (it is drawn by plotly in legends and hover labels)
    first = data.flights[0]
    bad_vehicle = "<b onmouseover=alert(1)>q</b>"
    vehicles = (dataclasses.replace(first.vehicles[0], vehicle=bad_vehicle), *first.vehicles[1:])
    data = dataclasses.replace(
        data, flights=(dataclasses.replace(first, vehicles=vehicles), *data.flights[1:])
    )
    path = write_report(data, tmp_path / "report.html")
    opened = open_offline(path)
    names = [f.name for f in data.flights]
    page_data = check_report_page(opened, flights=names, calibrations=2)
    page = opened.page
    # the hostile name is shown as text, never parsed into an element, never run
    assert page.evaluate("document.querySelectorAll('img').length") == 0
    assert page.evaluate("document.querySelectorAll('b[onmouseover]').length") == 0
    legend = page.evaluate(
        "Array.from(document.querySelectorAll('#flight-0 .legendtext')).map(e => e.textContent)"
    )
    assert bad_vehicle in legend, legend
    assert page.evaluate("typeof window.__pwned") == "undefined"
    assert page.title() == "rotequil-logs report: hand-built campaign"
    assert HOSTILE in page.inner_text("body")
    # plotly draws the name as text too (the timeline's title)
    titles = page.evaluate(
        "Array.from(document.querySelectorAll('#flight-0 .gtitle')).map(e => e.textContent)"
    )
    assert any(HOSTILE in t for t in titles), titles
    assert page_data["flights"][0]["name"] == HOSTILE
    assert page_data["campaign"]["eta"] == pytest.approx(0.77)


def test_the_policy_blocks_a_script_the_page_did_not_bring(
    tmp_path: Path, open_offline: Callable[[Path], OfflinePage]
) -> None:
    # were some input ever to slip an inline script in, the Content-Security-Policy stops it
    html = write_report(report_data(n_pairs=1), tmp_path / "r.html").read_text(encoding="utf-8")
    injected = html.replace("</body>", "<script>window.__injected = 1;</script>\n</body>")
    path = tmp_path / "injected.html"
    path.write_text(injected, encoding="utf-8")
    opened = open_offline(path)
    opened.page.wait_for_selector("#campaign-saving .main-svg", timeout=20_000)
    assert opened.page.evaluate("typeof window.__injected") == "undefined"
    assert any("Content Security Policy" in e for e in opened.errors), opened.errors
