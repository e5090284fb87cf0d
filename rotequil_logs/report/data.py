"""What the campaign report shows, as plain frozen values.

The report is rendered from a :class:`ReportData`, never from pipeline or
store objects directly, so it can be built from a fresh
:class:`~rotequil_logs.pipeline.CampaignResult`, from a
:class:`~rotequil_logs.store.Store`, or by a test from hand-made streams
(see :mod:`rotequil_logs.report.build`).

Traces are kept at full rate here; they are downsampled only when drawn.
Statistics (windows, campaign rows) are computed by the analysis stages from
full-rate data and are shown as they are.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np
import numpy.typing as npt

from ..results import Alignment, Phase, SourceInfo, Window
from ..vocab import FlightMode

__all__ = [
    "MAX_POINTS",
    "TRACE_KINDS",
    "TRACE_LABELS",
    "BetaRow",
    "CalibrationInfo",
    "CampaignSummary",
    "FlightView",
    "ReportData",
    "Trace",
    "TraceKind",
    "VehicleFlight",
]

FloatArray = npt.NDArray[np.float64]

#: Most points drawn per trace by default (:attr:`ReportData.max_points`).
MAX_POINTS = 1200

#: The signals a flight's timeline shows, top to bottom.
TraceKind = Literal["power_w", "altitude_m", "omega_rad_s", "beta_deg", "tilt_deg", "voltage_v", "current_a"]
TRACE_KINDS: tuple[TraceKind, ...] = get_args(TraceKind)

#: Axis label of each trace kind.
TRACE_LABELS: Mapping[TraceKind, str] = {
    "power_w": "propulsion power (W)",
    "altitude_m": "altitude (m)",
    "omega_rad_s": "ω_C (rad/s)",
    "beta_deg": "β (deg)",
    "tilt_deg": "tilt (deg)",
    "voltage_v": "voltage (V)",
    "current_a": "current (A)",
}


@dataclass(frozen=True, slots=True)
class Trace:
    """One signal of one vehicle's flight at full rate, or already reduced for display.

    Attributes
    ----------
    t_s : numpy.ndarray
        Sample times on the vehicle's flight timeline, s.
    values : numpy.ndarray
        Values in the unit of the trace kind (NaN where not valid).
    display_points : int or None
        None: full rate. Otherwise the samples are those
        :func:`~rotequil_logs.report.downsample.minmax_indices` keeps for
        this many points (:meth:`for_display`), so a figure drawn with that
        many points is the full trace's.
    """

    t_s: FloatArray
    values: FloatArray
    display_points: int | None = None

    def for_display(self, max_points: int) -> Trace:
        """The samples a figure of at most ``max_points`` points per trace draws (min-max, peaks kept).

        Drawing the result with ``max_points`` gives the same figure as drawing
        this trace; it is what a worker sends back instead of the full rate.
        """
        if self.display_points is not None:
            return self
        from .downsample import minmax_indices

        idx = minmax_indices(self.values, max_points)
        return Trace(self.t_s[idx], self.values[idx], display_points=max_points)

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=np.float64)
        v = np.asarray(self.values, dtype=np.float64)
        if t.shape != v.shape or t.ndim != 1:
            raise ValueError(f"a trace needs 1-D t_s and values of one length, got {t.shape} and {v.shape}")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "values", v)


@dataclass(frozen=True, slots=True)
class VehicleFlight:
    """One vehicle's part of a flight.

    Attributes
    ----------
    vehicle : str
        Vehicle name.
    traces : Mapping[TraceKind, Trace]
        The signals measured (a kind not measured is absent).
    phases, windows, alignment, sources
        As the pipeline produced them (times on this vehicle's timeline).
    time_offset_s : float
        Added to this vehicle's times to put them on the flight's common
        axis (the first vehicle's timeline), s; from a source both vehicles
        share (motion capture), else 0.
    calibration : str or None
        The calibration record applied (path), ``None`` for the identity.
    warnings : tuple of str
        Every warning raised while processing this vehicle's flight.
    """

    vehicle: str
    traces: Mapping[TraceKind, Trace] = field(default_factory=dict)
    phases: tuple[Phase, ...] = ()
    windows: tuple[Window, ...] = ()
    alignment: tuple[Alignment, ...] = ()
    sources: tuple[SourceInfo, ...] = ()
    time_offset_s: float = 0.0
    calibration: str | None = None
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class FlightView:
    """One flight of the campaign: both vehicles together.

    Attributes
    ----------
    name : str
        The flight's name in the pipeline.
    mode : {"static", "rotating"} or None
        The mode the experimenter declared.
    beta_ref_deg : float or None
        Reference tether angle, deg.
    vehicles : tuple of VehicleFlight
        Each vehicle's part.
    """

    name: str
    mode: FlightMode | None
    beta_ref_deg: float | None
    vehicles: tuple[VehicleFlight, ...]


@dataclass(frozen=True, slots=True)
class BetaRow:
    """Static against rotating at one tether angle (one ``campaign.rows[]`` entry).

    Powers are per vehicle, W: the mean over the windows of every vehicle
    and flight at this β and mode. ``*_std_w`` is the spread of the
    window power (the pooled standard deviation of the samples),
    ``*_ci95_w`` the 95 % interval of the mean. ``saving_pct`` is
    ``100 (1 − rotating/static)`` with its 95 % interval and the p-value of
    "no difference"; ``model_*`` are the actuator-disk model's values.
    """

    beta_deg: float
    static_power_w: float | None
    rotating_power_w: float | None
    saving_pct: float | None
    saving_ci95_pct: tuple[float, float] | None
    p_value: float | None
    model_saving_pct: float | None
    static_std_w: float | None = None
    rotating_std_w: float | None = None
    static_ci95_w: tuple[float, float] | None = None
    rotating_ci95_w: tuple[float, float] | None = None
    n_static: int = 0
    n_rotating: int = 0
    model_static_power_w: float | None = None
    model_rotating_power_w: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The row as ``run --json`` prints it (DESIGN.md keys first, then the extras)."""
        d = dataclasses.asdict(self)
        for key in ("saving_ci95_pct", "static_ci95_w", "rotating_ci95_w"):
            d[key] = list(d[key]) if d[key] is not None else None
        return d


@dataclass(frozen=True, slots=True)
class CampaignSummary:
    """The fits across flights: per-β rows, the power-train efficiency η and drag k.

    ``eta`` is the ratio model / measured power (P_measured = P_model / η);
    ``drag_k`` the fitted parasitic-drag coefficient (kg/m) where fitted.
    ``document`` is the pipeline's own JSON of these fits (``run --json``'s
    ``campaign``) when they came from it.
    """

    rows: tuple[BetaRow, ...] = ()
    eta: float | None = None
    eta_ci95: tuple[float, float] | None = None
    drag_k: float | None = None
    warnings: tuple[str, ...] = ()
    document: Mapping[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """``run --json``'s ``campaign``: the pipeline's document, else ``{rows, eta, eta_ci95, drag_k}``."""
        if self.document is not None:
            return dict(self.document)
        return {
            "rows": [r.to_dict() for r in self.rows],
            "eta": self.eta,
            "eta_ci95": list(self.eta_ci95) if self.eta_ci95 is not None else None,
            "drag_k": self.drag_k,
        }


@dataclass(frozen=True, slots=True)
class CalibrationInfo:
    """One calibration record shown in the report.

    Attributes
    ----------
    path : str or None
        Where the record was loaded from.
    sha256 : str or None
        SHA-256 of the record file.
    calibration : Calibration
        The record itself.
    """

    path: str | None
    sha256: str | None
    calibration: Any  # rotequil_logs.calibration.Calibration (kept light to import)


@dataclass(frozen=True, slots=True)
class ReportData:
    """Everything the campaign report shows.

    Attributes
    ----------
    title : str
        The campaign's name.
    flights : tuple of FlightView
        Every flight that was processed.
    campaign : CampaignSummary
        The fits across flights.
    params : SystemParams
        The system the model curves use.
    calibrations : tuple of CalibrationInfo
        One per vehicle.
    parameters : Mapping[str, Any]
        The run's parameters as shown in the provenance (``system``,
        ``window``, ``segmentation``, the pipeline file...).
    errors : tuple of (str, str)
        ``(source, error)`` of every flight that failed.
    warnings : tuple of str
        Campaign-level warnings (the flights' own are in their vehicles).
    tool_version : str
        ``rotequil_logs.__version__`` that wrote the report.
    created_utc : str
        ISO-8601 time the report was made.
    max_points : int
        Most points drawn per trace (display only).
    """

    title: str
    flights: tuple[FlightView, ...]
    campaign: CampaignSummary
    params: Any  # rotequil_logs.model.params.SystemParams
    calibrations: tuple[CalibrationInfo, ...] = ()
    parameters: Mapping[str, Any] = field(default_factory=dict)
    errors: tuple[tuple[str, str], ...] = ()
    warnings: tuple[str, ...] = ()
    tool_version: str = ""
    created_utc: str = ""
    max_points: int = MAX_POINTS

    def all_warnings(self) -> list[tuple[str, str]]:
        """Every warning of the run as ``(where, text)``: campaign, flights, windows, calibrations."""
        out: list[tuple[str, str]] = [("campaign", w) for w in (*self.warnings, *self.campaign.warnings)]
        for f in self.flights:
            for v in f.vehicles:
                where = f"{f.name} / {v.vehicle}"
                out.extend((where, w) for w in v.warnings)
                for win in v.windows:
                    out.extend(
                        (f"{where} / window {win.start_s:.1f}–{win.end_s:.1f} s", w) for w in win.warnings
                    )
        for c in self.calibrations:
            out.extend((f"calibration {c.calibration.vehicle}", w) for w in c.calibration.warnings)
        seen: set[tuple[str, str]] = set()
        unique = []
        for item in out:
            if item not in seen:
                seen.add(item)
                unique.append(item)
        return unique

    def inputs(self) -> list[SourceInfo]:
        """Every input file once (by path), in the order first met."""
        seen: dict[str, SourceInfo] = {}
        for f in self.flights:
            for v in f.vehicles:
                for s in v.sources:
                    seen.setdefault(s.path, s)
        return list(seen.values())
