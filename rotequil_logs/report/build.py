"""A :class:`~rotequil_logs.report.data.ReportData` from what the pipeline produced.

- :func:`vehicle_traces`: the timeline signals of one
  :class:`~rotequil_logs.pipeline.FlightResult` (propulsion power, altitude,
  ω_C, β, tilt, voltage, current) at full rate;
- :func:`flight_views`: flight results grouped into flights, both vehicles
  together, put on one time axis through a source they share;
- :func:`calibration_infos`: each vehicle's calibration record with the
  SHA-256 of its file;
- :func:`report_data` / :func:`report_data_from_campaign`: the whole
  report from flight results (the fits are the pipeline's
  :func:`~rotequil_logs.pipeline.campaign_result`);
- :func:`report_data_from_store`: the same from a store, no log read again
  (:func:`flight_results_from_store` rebuilds the results, the fits are
  made again with the same function).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..results import Alignment, Window
from ..vocab import FlightMode, check_mode
from .data import (
    BetaRow,
    CalibrationInfo,
    CampaignSummary,
    FlightView,
    ReportData,
    Trace,
    TraceKind,
    VehicleFlight,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..config import PipelineConfig
    from ..model.params import SystemParams
    from ..pipeline import CampaignResult, FlightResult
    from ..store import Store
    from ..streams import Stream

__all__ = [
    "calibration_infos",
    "campaign_document",
    "campaign_summary",
    "file_sha256",
    "flight_results_from_store",
    "flight_views",
    "group_flights",
    "report_data",
    "report_data_from_campaign",
    "report_data_from_store",
    "store_document",
    "traces_from_streams",
    "vehicle_traces",
]


def file_sha256(path: str | Path) -> str | None:
    """SHA-256 (hex) of a file's bytes, ``None`` when it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                digest.update(chunk)
    except OSError:
        return None
    return digest.hexdigest()


def _first_with(streams: Mapping[str, Stream], kind: str, columns: Iterable[str]) -> Stream | None:
    from ..streams import stream_kind

    cols = list(columns)
    for name in sorted(streams):
        s = streams[name]
        if stream_kind(name) == kind and all(c in s.valid_columns() for c in cols):
            return s
    return None


def _primary_battery(streams: Mapping[str, Stream]) -> Stream | None:
    from ..flight import primary_battery
    from ..streams import FlightLog

    return primary_battery(FlightLog(source=Path("."), format="", sha256="", duration_s=0.0, streams=streams))


def traces_from_streams(
    streams: Mapping[str, Stream], *, idle_power_w: float, params: SystemParams | None = None
) -> dict[TraceKind, Trace]:
    """The timeline signals found in a flight's canonical streams, at full rate.

    Power is propulsion power of the primary battery: the calibration
    stage's ``power_prop_w`` (calibrated V·I minus the idle power), else
    voltage × current minus ``idle_power_w``; current is the calibrated
    ``current_true_a`` where there is one; a flight with thrust but no current
    shows the actuator-disk power of its thrust. Altitude is the local position's ``z_m``
    (else the first pose's). ω_C, β and tilt come from the ``kinematics``
    stream where there is one; tilt otherwise from the attitude quaternion.

    Parameters
    ----------
    streams : Mapping[str, Stream]
        Canonical streams by name (a flight log's, or as read back from a store).
    idle_power_w : float
        The idle power of the calibration applied, W.
    params : SystemParams, optional
        The system, for the actuator-disk power of a ``thrust`` stream where
        the flight has no current (as its windows have).

    Returns
    -------
    dict
        Trace kind -> :class:`Trace`; kinds not measured are absent.
    """
    out: dict[TraceKind, Trace] = {}
    battery = _primary_battery(streams)
    if battery is not None:
        valid = battery.valid_columns()
        current = "current_true_a" if "current_true_a" in valid else "current_a"
        if "voltage_v" in valid:
            out["voltage_v"] = Trace(battery.t_s, battery["voltage_v"])
        if current in valid:
            out["current_a"] = Trace(battery.t_s, battery[current])
        if "power_prop_w" in valid:  # the calibration stage's propulsion power (what the windows use)
            out["power_w"] = Trace(battery.t_s, battery["power_prop_w"])
        elif "voltage_v" in valid and current in valid:
            power = battery["voltage_v"] * battery[current] - float(idle_power_w)
            out["power_w"] = Trace(battery.t_s, power)
    thrust = streams.get("thrust")
    if "power_w" not in out and thrust is not None and "thrust_n" in thrust.valid_columns():
        from ..model.params import SystemParams
        from ..windows import thrust_power_w  # as the windows do for a flight without current

        system = params if params is not None else SystemParams()
        out["power_w"] = Trace(thrust.t_s, thrust_power_w(thrust["thrust_n"], params=system))
    pos = _first_with(streams, "local_position", ["z_m"]) or _first_with(streams, "pose", ["z_m"])
    if pos is not None:
        out["altitude_m"] = Trace(pos.t_s, pos["z_m"])
    kin = streams.get("kinematics")
    if kin is not None:
        valid = kin.valid_columns()
        kinds: tuple[TraceKind, ...] = ("omega_rad_s", "beta_deg", "tilt_deg")
        for kind in kinds:
            if kind in valid:
                out[kind] = Trace(kin.t_s, kin[kind])
    if "tilt_deg" not in out:
        att = _first_with(streams, "attitude", ["qw", "qx", "qy", "qz"])
        if att is not None:
            from ..kinematics import tilt_deg

            out["tilt_deg"] = Trace(att.t_s, tilt_deg(att["qw"], att["qx"], att["qy"], att["qz"]))
    return out


def vehicle_traces(result: FlightResult) -> dict[TraceKind, Trace]:
    """The timeline signals of one vehicle's flight (:func:`traces_from_streams` of its log and kinematics).

    A result whose worker already made them (:attr:`~rotequil_logs.pipeline.PreparedFlight.traces`,
    reduced for display) gives those.
    """
    prepared = getattr(result.prepared, "traces", None)
    if prepared is not None:
        return dict(prepared)
    streams = dict(result.log.streams)
    kin = getattr(result.kinematics, "stream", None)
    if kin is not None and "kinematics" not in streams:
        streams["kinematics"] = kin
    return traces_from_streams(
        streams, idle_power_w=float(result.calibration.idle_power_w), params=result.params
    )


def _shared_offset(first: Sequence[Alignment], other: Sequence[Alignment]) -> float:
    """Shift putting a vehicle's timeline on the first vehicle's, through a source both aligned (0 when none)."""
    mine = {a.source: a for a in first if a.method not in ("none", "primary")}
    for a in other:
        b = mine.get(a.source)
        if b is not None and a.method not in ("none", "primary"):
            return float(b.offset_s - a.offset_s)  # t_first = t_src + b = (t_other - a) + b
    return 0.0


def group_flights(
    parts: Iterable[tuple[str, FlightMode | None, float | None, VehicleFlight]],
) -> tuple[FlightView, ...]:
    """Vehicle flights grouped by flight name (order first met), each vehicle put on the first's time axis.

    Parameters
    ----------
    parts : iterable of (name, mode, beta_ref_deg, VehicleFlight)
        One per vehicle and flight.
    """
    groups: dict[str, list[tuple[FlightMode | None, float | None, VehicleFlight]]] = {}
    for name, mode, beta, vf in parts:
        groups.setdefault(name, []).append((mode, beta, vf))
    views = []
    for name, members in groups.items():
        mode, beta, first = members[0]
        vehicles = [first] + [
            dataclasses.replace(vf, time_offset_s=_shared_offset(first.alignment, vf.alignment))
            for _, _, vf in members[1:]
        ]
        views.append(FlightView(name=name, mode=mode, beta_ref_deg=beta, vehicles=tuple(vehicles)))
    return tuple(views)


def flight_views(
    results: Sequence[FlightResult],
    *,
    modes: Mapping[str, tuple[FlightMode | None, float | None]] | None = None,
) -> tuple[FlightView, ...]:
    """Group flight results (one per vehicle and flight) into flights, in the order first met.

    Parameters
    ----------
    results : sequence of FlightResult
        What the pipeline produced.
    modes : mapping, optional
        Flight name -> ``(mode, beta_ref_deg)`` overriding what the results
        carry (from the pipeline TOML).
    """
    parts = []
    for r in results:
        mode, beta = (modes or {}).get(r.name, (r.mode, r.beta_ref_deg))
        vf = VehicleFlight(
            vehicle=r.vehicle,
            traces=vehicle_traces(r),
            phases=tuple(r.phases),
            windows=tuple(r.windows),
            alignment=tuple(r.alignment),
            sources=tuple(r.sources),
            calibration=r.calibration_record,
            warnings=tuple(r.warnings),
        )
        parts.append((r.name, mode, beta, vf))
    return group_flights(parts)


def calibration_infos(results: Iterable[FlightResult]) -> tuple[CalibrationInfo, ...]:
    """Each vehicle's calibration record once (identity maps left out), with its file's SHA-256."""
    seen: dict[str, CalibrationInfo] = {}
    for r in results:
        cal = r.calibration
        if getattr(cal, "is_identity", False) or r.vehicle in seen:
            continue
        path = r.calibration_record
        seen[r.vehicle] = CalibrationInfo(path, file_sha256(path) if path else None, cal)
    return tuple(seen.values())


# ------------------------------------------------------------------------------ campaign fits


def _pooled_std_w(windows: Sequence[Window]) -> float | None:
    """Spread of the power samples of several windows: sqrt(mean(std_i² + (m_i − m)²)), windows weighted equally."""
    pairs = [(w.power_mean_w, w.power_std_w) for w in windows if w.power_mean_w is not None]
    if not pairs or any(s is None for _, s in pairs):
        return None
    means = np.array([m for m, _ in pairs], dtype=np.float64)
    stds = np.array([s for _, s in pairs], dtype=np.float64)
    return float(np.sqrt(np.mean(stds**2 + (means - means.mean()) ** 2)))


def _group_key(flight: FlightResult, usable: Sequence[Window]) -> tuple[float, str] | None:
    """The (β, mode) group of a flight's windows, as :func:`~rotequil_logs.pipeline.campaign_result` forms them."""
    beta = flight.beta_ref_deg
    if beta is None:
        betas = [w.beta_mean_deg for w in usable if w.beta_mean_deg is not None]
        if not betas:
            return None
        beta = sum(betas) / len(betas)
    mode = flight.mode or ("rotating" if any((w.omega_mean_rad_s or 0.0) > 0.3 for w in usable) else "static")
    return round(float(beta), 1), mode


def campaign_summary(result: CampaignResult) -> CampaignSummary:
    """The report's view of the campaign fits of :func:`~rotequil_logs.pipeline.campaign_result`.

    The rows' numbers are the pipeline's; the report adds, per side, the
    spread of the window power (pooled standard deviation) and the 95 %
    interval of the group mean (:func:`rotequil_logs.comparison.group_mean`,
    the same estimate the comparison uses, with its degrees of freedom).
    ``document`` is the pipeline's ``campaign`` JSON, so the page and
    ``run --json`` carry the same numbers.
    """
    from .._student_t import t_ppf
    from ..comparison import group_mean

    groups: dict[tuple[float, str], list[Window]] = {}
    for f in result.flights:
        usable = [w for w in f.windows if w.power_mean_w is not None and w.power_ci95_w is not None]
        key = _group_key(f, usable) if usable else None
        if key is not None:
            groups.setdefault(key, []).extend(usable)

    def side(beta: float, mode: str) -> tuple[float | None, tuple[float, float] | None]:
        ws = groups.get((beta, mode), [])
        if not ws:
            return None, None
        g = group_mean(ws, what=f"{mode} windows")
        half = t_ppf(0.975, g.dof) * g.std_error_w
        return _pooled_std_w(ws), (g.mean_w - half, g.mean_w + half)

    rows = []
    for r in result.rows:
        s_std, s_ci = side(r.beta_deg, "static")
        r_std, r_ci = side(r.beta_deg, "rotating")
        rows.append(
            BetaRow(
                beta_deg=r.beta_deg,
                static_power_w=r.static_power_w,
                rotating_power_w=r.rotating_power_w,
                saving_pct=r.saving_pct,
                saving_ci95_pct=r.saving_ci95_pct,
                p_value=r.p_value,
                model_saving_pct=r.model_saving_pct,
                static_std_w=s_std,
                rotating_std_w=r_std,
                static_ci95_w=s_ci,
                rotating_ci95_w=r_ci,
                n_static=r.n_static,
                n_rotating=r.n_rotating,
                model_static_power_w=r.model_static_power_w,
                model_rotating_power_w=r.model_rotating_power_w,
            )
        )
    return CampaignSummary(
        rows=tuple(rows),
        eta=result.eta,
        eta_ci95=result.eta_ci95,
        drag_k=result.drag_k,
        warnings=tuple(result.warnings),
        document=result.campaign_dict(),
    )


# ------------------------------------------------------------------------------ whole reports


def _now_utc() -> str:
    from datetime import UTC, datetime

    return datetime.now(UTC).isoformat(timespec="seconds")


def _parameters(config: PipelineConfig | None, pipeline: Path | None) -> dict[str, Any]:
    if config is None:
        return {"pipeline": str(pipeline) if pipeline is not None else None}
    return {
        "pipeline": str(pipeline) if pipeline is not None else None,
        "pipeline_sha256": file_sha256(pipeline) if pipeline is not None else None,
        "system": config.system.model_dump(mode="json"),
        "window": config.window.model_dump(mode="json"),
        "segmentation": config.segmentation.model_dump(mode="json"),
    }


def report_data(
    results: Sequence[FlightResult],
    *,
    errors: Iterable[tuple[str, str]] = (),
    config: PipelineConfig | None = None,
    pipeline: Path | None = None,
    campaign: CampaignResult | None = None,
    title: str | None = None,
    params: SystemParams | None = None,
) -> ReportData:
    """A :class:`ReportData` from flight results (one per vehicle and flight).

    Parameters
    ----------
    results : sequence of FlightResult
        What the pipeline produced.
    errors : iterable of (source, error)
        Flights that failed.
    config : PipelineConfig, optional
        The pipeline (modes, reference β, parameters, the campaign's name).
    pipeline : Path, optional
        The pipeline file (for the provenance).
    campaign : CampaignResult, optional
        The campaign fits; :func:`~rotequil_logs.pipeline.campaign_result` of
        ``results`` when not given.
    title : str, optional
        Overrides the campaign's name.
    params : SystemParams, optional
        The system (default: the config's, else the results', else the paper's).
    """
    from .. import __version__
    from ..model.params import SystemParams
    from ..pipeline import FlightError, campaign_result

    modes = {f.name: (f.mode, f.beta_deg) for f in config.flights} if config is not None else None
    views = flight_views(results, modes=modes)
    system = params or (config.params if config is not None else None)
    if system is None:
        system = results[0].params if results else SystemParams()
    errors = tuple(errors)
    name = title or (config.campaign.name if config is not None else "campaign")
    if campaign is None:
        campaign = campaign_result(name, results, [FlightError(s, e) for s, e in errors], params=system)
    return ReportData(
        title=name,
        flights=views,
        campaign=campaign_summary(campaign),
        params=system,
        calibrations=calibration_infos(results),
        parameters=_parameters(config, pipeline),
        errors=errors,
        tool_version=__version__,
        created_utc=_now_utc(),
    )


def report_data_from_campaign(
    result: CampaignResult, *, config: PipelineConfig | None = None, pipeline: Path | None = None
) -> ReportData:
    """A :class:`ReportData` from :func:`rotequil_logs.pipeline.run_campaign`'s result (its fits as they are)."""
    return report_data(
        result.flights,
        errors=[(e.source, e.error) for e in result.errors],
        config=config,
        pipeline=pipeline,
        campaign=result,
        title=result.name,
        params=result.params,
    )


def campaign_document(flights: Sequence[FlightResult], data: ReportData, report: Path) -> dict[str, Any]:
    """The ``run --json`` document: ``report``, ``flights`` (as ``ingest --json``), ``campaign``, ``errors``.

    ``campaign`` is the report's own :class:`CampaignSummary`, so the page and
    the JSON carry the same numbers.
    """
    return {
        "report": str(report),
        "flights": [f.to_dict() for f in flights],
        "campaign": data.campaign.to_dict(),
        "errors": [{"source": s, "error": e} for s, e in data.errors],
    }


# ------------------------------------------------------------------------------ from a store

#: Stream kinds the report reads back from a store (the rest stay on disk).
_REPORT_KINDS = ("battery", "local_position", "pose", "attitude", "kinematics", "thrust")


def _stored_calibration(store: Store, row: Mapping[str, Any]) -> tuple[Any, str | None, str | None]:
    """The calibration a stored flight used: its record file when unchanged, else what the catalog kept."""
    from ..calibration import Calibration
    from ..errors import RotequilError

    path = row.get("record_path")
    sha = row.get("record_sha256")
    if path and Path(path).is_file() and (sha is None or file_sha256(path) == sha):
        try:
            return Calibration.load(path), path, sha
        except RotequilError:
            pass  # changed or damaged since: fall back to the catalog's numbers
    cal = Calibration(
        vehicle=str(row.get("vehicle") or ""),
        slope=float(row.get("slope") or 1.0),
        offset_a=float(row.get("offset_a") or 0.0),
        idle_power_w=float(row.get("idle_power_w") or 0.0),
        warnings=tuple(row.get("warnings") or ()),
    )
    return cal, path, sha


def _alignment_from(doc: Any) -> tuple[Alignment, ...]:
    out = []
    for a in doc or ():
        try:
            out.append(
                Alignment(
                    str(a["source"]),
                    float(a["offset_s"]),
                    str(a.get("method", "")),
                    float(a.get("confidence", 0.0)),
                    str(a.get("detail", "")),
                )
            )
        except (KeyError, TypeError, ValueError):
            continue  # an entry written by an older version without these keys
    return tuple(out)


def flight_results_from_store(store: Store, *, names: Sequence[str] | None = None) -> list[FlightResult]:
    """The stored flights as :class:`~rotequil_logs.pipeline.FlightResult` values, without reading any log.

    Each carries what the report needs: the stored streams of the kinds it
    draws (battery, position, poses, attitude, kinematics), the sources,
    calibration, phases, windows, alignment and warnings.

    Parameters
    ----------
    store : Store
        The result store.
    names : sequence of str, optional
        Only these flight names, in this order (a pipeline's flights).

    Raises
    ------
    StoreError
        When the store does not exist or holds none of the flights.
    """
    from ..errors import StoreError
    from ..model.params import SystemParams
    from ..pipeline import FlightResult
    from ..streams import FlightLog, stream_kind

    if not store.catalog_path.is_file():
        raise StoreError(
            f"{store.root} is not a result store (no {store.catalog_path.name}); "
            "run `rotequil-logs run PIPELINE.toml --store DIR` first."
        )
    # every catalog query in one connection (each would open the catalog again, ~13 ms a query);
    # the streams' Parquet files are read after it, so writers wait only for the catalog reads
    with store.reading():
        rows = store.flights()
        if names is not None:
            wanted = list(names)
            rows = sorted((r for r in rows if r.get("name") in wanted), key=lambda r: wanted.index(r["name"]))
        if not rows:
            raise StoreError(
                f"store {store.root} holds no flights{' of the pipeline' if names is not None else ''}; "
                "run `rotequil-logs run PIPELINE.toml` to fill it."
            )
        catalog = []
        for row in rows:
            fid = str(row["flight_id"])
            names_here = [n for n in store.stream_names(fid) if stream_kind(n) in _REPORT_KINDS]
            catalog.append(
                (
                    fid,
                    row,
                    store.calibrations(fid),
                    names_here,
                    tuple(store.sources(fid)),
                    tuple(store.phases(fid)),
                    tuple(store.windows(fid)),
                )
            )
    out = []
    for fid, row, cal_rows, stream_names, sources, phases, windows in catalog:
        summary = row.get("summary")
        doc: dict[str, Any] = json.loads(summary) if isinstance(summary, str) else dict(summary or {})
        cal, cal_path, _ = _stored_calibration(store, cal_rows[0]) if cal_rows else (None, None, None)
        vehicle = str(row.get("vehicle") or "")
        if cal is None or (cal_rows and cal_rows[0].get("identity")):
            from ..calibration import identity_calibration

            cal, cal_path = identity_calibration(vehicle), None
        streams = {name: store.load_stream(fid, name) for name in stream_names}
        log = FlightLog(
            source=Path(str(row.get("source_path") or (sources[0].path if sources else fid))),
            format=str(row.get("format") or ""),
            sha256=str(row.get("sha256") or ""),
            duration_s=float(row.get("duration_s") or 0.0),
            streams=streams,
        )
        mode = row.get("mode")
        out.append(
            FlightResult(
                name=str(row.get("name") or doc.get("name") or fid),
                vehicle=vehicle,
                log=log,
                sources=sources,
                calibration=cal,
                calibration_record=cal_path,
                calibration_forced=bool(cal_rows[0].get("forced")) if cal_rows else False,
                params=SystemParams(),
                summary=doc,
                mode=check_mode(mode) if mode else None,
                beta_ref_deg=row.get("beta_ref_deg"),
                tags=json.loads(row["tags"])
                if isinstance(row.get("tags"), str)
                else dict(row.get("tags") or {}),
                alignment=_alignment_from(doc.get("alignment")),
                phases=phases,
                windows=windows,
                warnings=tuple(str(w) for w in doc.get("warnings") or ()),
            )
        )
    return out


def report_data_from_store(
    store: Store,
    *,
    config: PipelineConfig | None = None,
    pipeline: Path | None = None,
    title: str | None = None,
) -> ReportData:
    """A :class:`ReportData` from what a store holds, without reading any log.

    The campaign fits are made again from the stored windows (the same
    :func:`~rotequil_logs.pipeline.campaign_result` ``run`` uses). With a
    pipeline ``config``, only the flights it names are reported, in its order,
    with its modes, tether angles and system; otherwise every stored flight,
    with the modes and angles stored with them and the paper's system.

    Raises
    ------
    StoreError
        When the store does not exist or holds none of the flights.
    """
    results = flight_results_from_store(store, names=[f.name for f in config.flights] if config else None)
    data = report_data(
        results, config=config, pipeline=pipeline, title=title or (None if config else f"store {store.root}")
    )
    parameters = dict(data.parameters)
    parameters["store"] = str(store.root)
    if config is None:
        parameters["system"] = (
            "the paper's vehicle (no pipeline given: pass the PIPELINE.toml for its [system])"
        )
    return dataclasses.replace(data, parameters=parameters)


def store_document(data: ReportData, report: Path) -> dict[str, Any]:
    """The ``report --json`` document: ``report``, ``flights`` (windows per vehicle), ``campaign``, ``errors``."""
    from .campaign import report_page_data

    page = report_page_data(data)
    return {"report": str(report), "flights": page["flights"], "campaign": page["campaign"], "errors": []}
