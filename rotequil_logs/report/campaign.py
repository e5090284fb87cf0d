"""The campaign report: one self-contained HTML file from a :class:`ReportData`.

Sections: the campaign summary (static against rotating per β with their
uncertainty, the model curves with the measured points, measured/model and
η, power over ω_C), every flight (timeline of both vehicles with phases and
windows, tables of windows, phases and clock alignment), every vehicle's
calibration (the calibration page's fit and residual panels), and the
provenance (tool version, input files with SHA-256, calibration records,
parameters, every warning).

The numbers behind the tables are also in the page as JSON
(``<script type="application/json" id="page-data">``): ``campaign`` is
exactly ``run --json``'s ``campaign`` and ``windows`` lists every window.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..atomic import write_bytes_atomic
from .data import FlightView, ReportData
from .page import PageFigure, prepare_page, render_page_bytes

if TYPE_CHECKING:  # pragma: no cover
    from ..pipeline import Workers

__all__ = [
    "calibration_figure_data",
    "flight_figure_data",
    "prepare_report",
    "render_report",
    "render_report_bytes",
    "report_page_data",
    "write_report",
]


#: The campaign report's template.
_TEMPLATE = "campaign.html.j2"


def report_page_data(data: ReportData) -> dict[str, Any]:
    """The machine-readable numbers of the report (the ``page-data`` block).

    Returns
    -------
    dict
        ``title``, ``tool_version``, ``created_utc``, ``campaign`` (as ``run
        --json`` prints it), ``flights`` (``{name, mode, beta_ref_deg,
        vehicles: [{vehicle, windows, phases, alignment}]}``), ``errors``.
    """
    return {
        "title": data.title,
        "tool_version": data.tool_version,
        "created_utc": data.created_utc,
        "campaign": data.campaign.to_dict(),
        "flights": [
            {
                "name": f.name,
                "mode": f.mode,
                "beta_ref_deg": f.beta_ref_deg,
                "vehicles": [
                    {
                        "vehicle": v.vehicle,
                        "windows": [w.to_dict() for w in v.windows],
                        "phases": [p.to_dict() for p in v.phases],
                        "alignment": [a.to_dict() for a in v.alignment],
                    }
                    for v in f.vehicles
                ],
            }
            for f in data.flights
        ],
        "errors": [{"source": s, "error": e} for s, e in data.errors],
    }


#: The campaign summary's figures: (div id, builder in :mod:`.figures`, caption).
_SUMMARY: tuple[tuple[str, str, str], ...] = (
    (
        "campaign-power-beta",
        "power_vs_beta_measured_figure",
        "Lines: the actuator-disk model per vehicle (dashed: divided by the fitted η). "
        "Diamonds: mean window power per β with ± one standard deviation; circles: every window.",
    ),
    (
        "campaign-saving",
        "saving_figure",
        "Saving = 100 (1 − rotating / static) with its 95 % confidence interval; line: the model.",
    ),
    (
        "campaign-ratio",
        "ratio_figure",
        "Each window's measured power over the model's at its measured β and ω_C; "
        "black: 1/η with its 95 % interval.",
    ),
    (
        "campaign-power-omega",
        "power_vs_omega_measured_figure",
        "Model power over the formation rate for the campaign's tether angles (× at ω*), "
        "with the measured rotating windows.",
    ),
)


def prepare_report() -> None:
    """Load now what rendering the report loads on first use (its template, plotly.js), e.g. while workers run."""
    prepare_page(_TEMPLATE)


def _summary_figure(builder: str, data: ReportData) -> dict[str, Any]:
    """The summary figure ``builder`` as page data, from its spec (``builder + "_spec"``), without plotly."""
    from . import figures
    from .plotly_json import page_figure

    return page_figure(getattr(figures, f"{builder}_spec")(data))


def flight_figure_data(flight: FlightView, max_points: int) -> dict[str, Any]:
    """The report's timeline figure of one flight, as page data (what a worker builds).

    Parameters
    ----------
    flight : FlightView
        The flight, every vehicle (:func:`rotequil_logs.report.build.flight_views`).
    max_points : int
        :attr:`ReportData.max_points`.
    """
    from .figures import flight_timeline_figure_data

    return flight_timeline_figure_data(flight, max_points=max_points)


def _calibration_figure(calibration: Any) -> dict[str, Any]:
    from ..calibration.page import calibration_fit_figure_spec
    from .plotly_json import page_figure

    return page_figure(calibration_fit_figure_spec(calibration))


def calibration_figure_data(record: str | PathLike[str]) -> dict[str, Any]:
    """The report's figure of one calibration record file, as page data (what a worker builds).

    Parameters
    ----------
    record : path
        The record (``calibration/VEHICLE.json``), as a flight result's
        :attr:`~rotequil_logs.pipeline.FlightResult.calibration_record` names it.
    """
    from ..calibration import Calibration

    return _calibration_figure(Calibration.load(record))


def _figures(
    data: ReportData,
    workers: Workers | None = None,
    flight_figures: Mapping[str, Any] | None = None,
    calibration_figures: Mapping[str, Any] | None = None,
) -> tuple[list[PageFigure], dict[str, Any]]:
    """Every figure of the report, built by ``workers`` where given (all at once), else here."""
    run: Any = workers.submit if workers is not None else (lambda fn, *a: _Done(fn(*a)))
    made = flight_figures or {}
    made_calibrations = calibration_figures or {}
    # the figures are independent: all submitted first, so the workers build them side by side
    summary_jobs = [(div, run(_summary_figure, builder, data), cap) for div, builder, cap in _SUMMARY]
    flight_jobs = [
        made[f.name] if f.name in made else run(flight_figure_data, f, data.max_points) for f in data.flights
    ]
    calibration_jobs = [
        made_calibrations[c.path]
        if c.path is not None and c.path in made_calibrations
        else run(_calibration_figure, c.calibration)
        for c in data.calibrations
    ]
    if workers is not None and workers.jobs > 1:
        prepare_page(_TEMPLATE)  # this process waits for the figures: load the page meanwhile
    summary = [PageFigure(div, job.result(), caption=cap) for div, job, cap in summary_jobs]
    flights = [PageFigure(f"flight-{i}", _value(job)) for i, job in enumerate(flight_jobs)]
    calibrations = [PageFigure(f"calibration-{i}", _value(job)) for i, job in enumerate(calibration_jobs)]
    ids = {
        "summary": summary,
        "flights": flights,
        "calibrations": calibrations,
    }
    return [*summary, *flights, *calibrations], ids


def _value(job: Any) -> dict[str, Any]:
    """A figure, or the value of a Future of one."""
    value: dict[str, Any] = job if isinstance(job, dict) else job.result()
    return value


class _Done:
    """A value standing in for a finished Future (figures built here, in order)."""

    def __init__(self, value: dict[str, Any]) -> None:
        self.value = value

    def result(self) -> dict[str, Any]:
        return self.value


def render_report(
    data: ReportData,
    *,
    workers: Workers | None = None,
    flight_figures: Mapping[str, Any] | None = None,
    calibration_figures: Mapping[str, Any] | None = None,
) -> str:
    """The campaign report as one self-contained HTML document: the text of :func:`render_report_bytes`."""
    page = render_report_bytes(
        data, workers=workers, flight_figures=flight_figures, calibration_figures=calibration_figures
    )
    return page.decode("utf-8")


def render_report_bytes(
    data: ReportData,
    *,
    workers: Workers | None = None,
    flight_figures: Mapping[str, Any] | None = None,
    calibration_figures: Mapping[str, Any] | None = None,
) -> bytes:
    """The campaign report as one self-contained HTML document, UTF-8 (what ``run`` and ``report`` write).

    Parameters
    ----------
    data : ReportData
        What to show (see :mod:`rotequil_logs.report.build` to make one from
        a campaign result or a store).
    workers : Workers, optional
        An open :class:`~rotequil_logs.pipeline.Workers` pool: the figures
        are built in its processes (the same page).
    flight_figures : Mapping, optional
        Flight name -> its timeline figure made already (:func:`flight_figure_data`
        of the same flight view, or a Future of it), e.g. while other flights ran.
    calibration_figures : Mapping, optional
        Calibration record path (:attr:`CalibrationInfo.path`) -> its figure
        made already (:func:`calibration_figure_data`, or a Future of it).

    Returns
    -------
    bytes
        The HTML, UTF-8 (plotly.js inlined once; opens offline; a
        Content-Security-Policy lets only its own two scripts run).
    """
    from ..calibration.page import calibration_facts

    figures, groups = _figures(data, workers, flight_figures, calibration_figures)
    page_data = report_page_data(data)
    return render_page_bytes(
        _TEMPLATE,
        title=f"rotequil-logs report: {data.title}",
        figures=figures,
        data=page_data,
        report=data,
        groups=groups,
        calibration_facts=[calibration_facts(c.calibration) for c in data.calibrations],
        warnings=data.all_warnings(),
        inputs=data.inputs(),
        parameters_json=json.dumps(data.parameters, indent=2, sort_keys=True, default=str),
        system=data.params.to_dict() if hasattr(data.params, "to_dict") else {},
    )


def write_report(
    data: ReportData,
    path: str | PathLike[str],
    *,
    workers: Workers | None = None,
    flight_figures: Mapping[str, Any] | None = None,
) -> Path:
    """Render :func:`render_report` (figures in ``workers`` where given) and write it to ``path`` atomically.

    Parent folders are created.

    Raises
    ------
    StoreError
        If the file cannot be written.
    """
    return write_bytes_atomic(path, render_report_bytes(data, workers=workers, flight_figures=flight_figures))
