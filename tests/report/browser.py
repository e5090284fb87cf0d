"""What every campaign report must do in a real browser (used by the report, run and demo tests)."""

from __future__ import annotations

from typing import Any

from tests.report.conftest import OfflinePage

#: Figures of the campaign summary (always present).
SUMMARY_FIGURES = ("campaign-power-beta", "campaign-saving", "campaign-ratio", "campaign-power-omega")


def check_report_page(
    opened: OfflinePage, *, flights: list[str], calibrations: int, wait_ms: int = 20_000
) -> dict[str, Any]:
    """Assert the report drew every figure with data, shows the flight names as text, errs and fetches nothing.

    Returns the page's data block (``page-data``) for further checks.
    """
    page = opened.page
    expected = [
        *SUMMARY_FIGURES,
        *(f"flight-{i}" for i in range(len(flights))),
        *(f"calibration-{i}" for i in range(calibrations)),
    ]
    page.wait_for_function(
        "ids => ids.every(id => { const d = document.getElementById(id);"
        " return d && d.querySelector('.main-svg') && Array.isArray(d._fullData); })",
        arg=expected,
        timeout=wait_ms,
    )
    drawn = page.evaluate(
        "Array.from(document.querySelectorAll('.plotly-graph-div')).map(d => ({id: d.id,"
        " traces: (d._fullData || []).length,"
        " points: (d._fullData || []).reduce((n, t) => n + (t.x ? t.x.length : 0), 0),"
        " svg: d.querySelectorAll('.main-svg').length}))"
    )
    assert [d["id"] for d in drawn] == expected
    for d in drawn:
        assert d["traces"] > 0 and d["points"] > 0 and d["svg"] > 0, d
    names = page.evaluate("Array.from(document.querySelectorAll('.flight-name')).map(e => e.textContent)")
    assert names == flights
    assert opened.errors == []
    assert opened.requests == []
    data: dict[str, Any] = page.evaluate("JSON.parse(document.getElementById('page-data').textContent)")
    return data
