"""Pages and the campaign report.

- :mod:`.page`: the page layer every HTML page uses (jinja2 with
  autoescaping, one base template, plotly figures passed in as JSON data,
  plotly.js inlined once, a Content-Security-Policy by script hash).
- :mod:`.data`: :class:`ReportData`, what the campaign report shows.
- :mod:`.build`: :class:`ReportData` from a campaign result or a store.
- :mod:`.campaign`: :func:`render_report` / :func:`write_report`.

Importing this package is light; plotly is imported when figures are made.
"""

from __future__ import annotations

from .campaign import render_report, report_page_data, write_report
from .data import (
    BetaRow,
    CalibrationInfo,
    CampaignSummary,
    FlightView,
    ReportData,
    Trace,
    VehicleFlight,
)

__all__ = [
    "BetaRow",
    "CalibrationInfo",
    "CampaignSummary",
    "FlightView",
    "ReportData",
    "Trace",
    "VehicleFlight",
    "render_report",
    "report_page_data",
    "write_report",
]
