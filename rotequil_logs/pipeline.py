"""The pipeline as library code: one flight in, one :class:`FlightResult` out.

Every command is a thin layer over these functions, so a notebook, a test or a
cluster worker gets the same result as ``rotequil-logs``::

    process_flight(sources, vehicle=, calibration=, params=, options=) -> FlightResult
        open the sources -> name the vehicle -> check and apply the calibration
        -> align the other sources onto the vehicle log's clock -> kinematics
        -> segment -> windows -> compare with the model -> summarise
    ingest(paths, ...) -> IngestResult          group sources into flights, process each
    run_campaign(config) -> CampaignResult      every flight of a pipeline TOML, then the fits
    store_flight(store, result) -> flight id    the store is the only writer
    store_flights(store, results) -> ids        several flights, one catalog transaction

Each flight fails alone: an error in one is collected as ``{source, error}``
and the others go on.

Parallel work goes through one :class:`Workers` pool per command: its
processes are forked once, after the modules a flight needs are imported, so
each inherits them. A worker can also prepare what the caller will need of a
flight (:func:`prepare_flight`: the store's Parquet bytes, the report's
display traces) and send back a lean result (:func:`lean_result`); the
calling process alone commits the store.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, get_args

from .errors import MissingSignalError, RotequilError
from .options import SegmentationOptions, WindowOptions
from .results import Alignment, Phase, SourceInfo, Window
from .vocab import FlightMode

if TYPE_CHECKING:  # pragma: no cover
    from concurrent.futures import Future

    from .calibration import Calibration
    from .config import PipelineConfig
    from .model.params import SystemParams
    from .store import FlightWrite, Store
    from .streams import FlightLog

__all__ = [
    "REQUIREMENTS",
    "CampaignResult",
    "CampaignRow",
    "FlightError",
    "FlightResult",
    "IngestResult",
    "PartnerUse",
    "PreparedFlight",
    "ProcessOptions",
    "Requirement",
    "StoreWriter",
    "Workers",
    "campaign_modules",
    "campaign_options",
    "campaign_partners",
    "campaign_result",
    "campaign_tasks",
    "classify_source",
    "flight_write",
    "ingest_logs",
    "lean_result",
    "prepare_flight",
    "process_campaign_flight",
    "process_flight",
    "resolve_vehicle_name",
    "run_campaign",
    "store_flight",
    "store_flights",
]

#: What ``--require`` can ask of a flight's sources.
Requirement = Literal["power", "pose", "attitude"]
REQUIREMENTS: tuple[Requirement, ...] = get_args(Requirement)

SourceLike = str | PathLike[str]

#: When :func:`process_flight` reads its partners: always, or only where the kinematics uses one.
PartnerUse = Literal["always", "needed"]


@dataclass(frozen=True)
class ProcessOptions:
    """Everything about how a flight is processed besides its sources and vehicle.

    Attributes
    ----------
    mapping : path or None
        A user mapping TOML tried before the packaged one.
    force_calibration : bool
        Apply a calibration record made for another vehicle (recorded and warned).
    beta_ref_deg : float or None
        Reference tether angle, deg, used where the logs cannot measure β.
    mode : {"static", "rotating"} or None
        The flight's mode as the experimenter declared it.
    name : str or None
        Flight name (default: the primary source's file stem).
    offsets_s : Mapping[str, float]
        Forced clock offsets by source (file name, stem or path), s:
        ``flight t_s = source t_s + offset``.
    require : tuple of str
        Signals the sources must provide (``power``, ``pose``, ``attitude``).
    tags : Mapping[str, str]
        Free ``key=value`` tags stored with the flight.
    segmentation, window : options
        The ``[segmentation]`` and ``[window]`` tables.
    """

    mapping: Path | None = None
    force_calibration: bool = False
    beta_ref_deg: float | None = None
    mode: FlightMode | None = None
    name: str | None = None
    offsets_s: Mapping[str, float] = field(default_factory=dict)
    require: tuple[Requirement, ...] = ()
    tags: Mapping[str, str] = field(default_factory=dict)
    segmentation: SegmentationOptions = field(default_factory=lambda: SegmentationOptions())
    window: WindowOptions = field(default_factory=lambda: WindowOptions())


@dataclass(frozen=True)
class FlightResult:
    """One vehicle's flight, processed: what ``ingest --json`` prints and the store keeps.

    Attributes
    ----------
    name : str
        Flight name.
    vehicle : str
        Vehicle name.
    log : FlightLog
        The canonical log on the flight's timeline (the primary source's
        ``t_s``), calibrated, with the other sources' streams joined.
    sources : tuple of SourceInfo
        Every input file with its format, SHA-256 and clock offset.
    calibration : Calibration
        The record applied (the identity when none was given).
    calibration_record : str or None
        The record's path.
    calibration_forced : bool
        The record was applied with ``--force-calibration`` despite a vehicle mismatch.
    params : SystemParams
        The system's parameters the model comparison used.
    summary : dict
        The flight's battery and signal summary (:func:`rotequil_logs.flight.flight_summary`).
    alignment, phases, windows : tuples
        Filled by the analysis stages.
    kinematics : object or None
        The formation kinematics (β, ω_C, tilt) where computed.
    warnings : tuple of str
        Every warning raised while processing.
    prepared : object or None
        What a ``prepare`` function of :func:`run_campaign` made of the whole
        result where the flight ran (:class:`PreparedFlight`: the store's
        Parquet bytes and the report's display traces); None otherwise.
    """

    name: str
    vehicle: str
    log: FlightLog
    sources: tuple[SourceInfo, ...]
    calibration: Calibration
    calibration_record: str | None
    calibration_forced: bool
    params: SystemParams
    summary: Mapping[str, Any]
    mode: FlightMode | None = None
    beta_ref_deg: float | None = None
    tags: Mapping[str, str] = field(default_factory=dict)
    alignment: tuple[Alignment, ...] = ()
    phases: tuple[Phase, ...] = ()
    windows: tuple[Window, ...] = ()
    kinematics: Any = None
    warnings: tuple[str, ...] = ()
    prepared: Any = None

    def to_dict(self) -> dict[str, Any]:
        """The ``flights[]`` entry of ``ingest --json`` (DESIGN.md's contract)."""
        doc = dict(self.summary)
        doc.update(
            {
                "name": self.name,
                "vehicle": self.vehicle,
                "mode": self.mode,
                "beta_ref_deg": self.beta_ref_deg,
                "sources": [s.to_dict() for s in self.sources],
                "alignment": [a.to_dict() for a in self.alignment],
                "phases": [p.to_dict() for p in self.phases],
                "windows": [w.to_dict() for w in self.windows],
                "warnings": list(self.warnings),
                "tags": dict(self.tags),
            }
        )
        return doc


@dataclass(frozen=True)
class FlightError:
    """A flight (or source) that could not be processed: ``{source, error}``."""

    source: str
    error: str

    def to_dict(self) -> dict[str, str]:
        """``{source, error}``."""
        return {"source": self.source, "error": self.error}


@dataclass(frozen=True)
class IngestResult:
    """What :func:`ingest` did: the flights processed and the errors, each flight alone."""

    flights: tuple[FlightResult, ...]
    errors: tuple[FlightError, ...]


# ---------------------------------------------------------------------------------------------
# stages


def classify_source(log: FlightLog) -> Literal["vehicle", "pose"]:
    """``"vehicle"`` for a log carrying the vehicle's own data, ``"pose"`` for pose-only sources.

    A log is the vehicle's own when it has a battery, attitude, local
    position or thrust stream; one with only ``pose[...]`` streams (motion
    capture) is a pose source that joins the flight it overlaps.
    """
    own = {"battery", "attitude", "local_position", "thrust", "esc", "imu", "armed", "landed"}
    if any(s.kind in own for s in log.streams.values()):
        return "vehicle"
    if any(s.kind == "pose" for s in log.streams.values()):
        return "pose"
    return "vehicle"


def resolve_vehicle_name(log: FlightLog, *, requested: str | None, calibration: Calibration | None) -> str:
    """The vehicle's name: ``--vehicle``, else the record's, else the log's own id, else ``unnamed``."""
    return (
        requested
        or (calibration.vehicle if calibration is not None and not calibration.is_identity else None)
        or log.metadata.get("vehicle")
        or log.metadata.get("vehicle_uuid")
        or "unnamed"
    )


def _check_requirements(log: FlightLog, require: Sequence[Requirement], sources: Sequence[Path]) -> None:
    kinds = {s.kind for s in log.streams.values()}
    have = {
        "power": any("current_a" in s.valid_columns() for s in log.streams_of("battery"))
        or ("thrust" in kinds),
        "pose": bool(kinds & {"local_position", "pose"}),
        "attitude": "attitude" in kinds,
    }
    missing = [r for r in require if not have[r]]
    if missing:
        names = ", ".join(str(p) for p in sources)
        provides = ", ".join(sorted(log.streams)) or "no canonical streams"
        raise MissingSignalError(
            f"{names}: --require {' '.join(missing)} is not met: the sources carry no "
            f"{' and no '.join(missing)} signal; they provide {provides}."
        )


def _offset_for(path: Path, offsets: Mapping[str, float]) -> float | None:
    for key in (str(path), path.name, path.stem):
        if key in offsets:
            return float(offsets[key])
    return None


def _open_all(
    sources: Sequence[SourceLike | FlightLog], opts: ProcessOptions, *, vehicle: str | None = None
) -> list[FlightLog]:
    """Each source as a FlightLog: paths opened (``vehicle`` picks one of a multi-vehicle log), logs kept."""
    from .ingest import open_log

    return [
        open_log(Path(s), vehicle=vehicle, mapping=opts.mapping) if isinstance(s, str | PathLike) else s
        for s in sources
    ]


def process_flight(
    sources: Sequence[SourceLike | FlightLog],
    *,
    vehicle: str | None = None,
    calibration: Calibration | SourceLike | None = None,
    params: SystemParams | None = None,
    options: ProcessOptions | None = None,
    partners: Sequence[SourceLike | FlightLog] = (),
    partners_when: PartnerUse = "always",
) -> FlightResult:
    """Process one vehicle's flight from its sources.

    Parameters
    ----------
    sources : sequence of path or FlightLog
        The flight's logs; the first that carries the vehicle's own data is
        the primary (its ``t_s`` is the flight's timeline); pose-only
        sources (motion capture) are aligned onto it and joined.
    vehicle : str, optional
        Vehicle name (and which vehicle to read from multi-vehicle logs).
    calibration : Calibration or path, optional
        The vehicle's bench calibration record; the identity when None.
    params : SystemParams, optional
        The system's parameters (default: the paper's vehicle).
    options : ProcessOptions, optional
        Everything else.
    partners : sequence of path or FlightLog
        The other vehicles' own logs of the same formation flight: aligned
        onto this vehicle's clock and used for the kinematics (β from the
        vehicles' separation where no motion capture sees the payload). A
        partner that cannot be read or aligned is left out with a warning
        naming it; the flight goes on.
    partners_when : {"always", "needed"}
        ``"always"``: every partner is read, aligned and listed in the
        result's sources and alignment (what ``ingest`` does). ``"needed"``:
        only where the kinematics would use one
        (:func:`rotequil_logs.kinematics.partner_used`: the vehicle has a
        position and no source sees the payload); elsewhere they are not read
        at all and the result is the one without partners.

    Returns
    -------
    FlightResult

    Raises
    ------
    RotequilError
        Any user error (unreadable source, wrong calibration, unmet ``--require``,
        an unknown ``partners_when``...).
    """
    from . import flight as flight_mod
    from .calibration import Calibration, apply_to_log, coverage_warning, identity_calibration
    from .calibration.vehicle import check_calibration_vehicle, log_vehicle_ids
    from .kinematics import formation_kinematics, partner_used
    from .model.params import SystemParams
    from .segment import segment
    from .timeline import align, join, shift
    from .windows import compute_windows

    opts = options or ProcessOptions()
    system = params or SystemParams()
    record_path: str | None = None
    record: Calibration | None
    if calibration is None or isinstance(calibration, Calibration):
        record = calibration
    else:
        record_path = str(calibration)
        record = Calibration.load(calibration)
    if not sources:
        raise RotequilError("a flight needs at least one source log.")
    if partners_when not in get_args(PartnerUse):
        from .errors import ConfigError

        raise ConfigError(
            f"partners_when must be one of {', '.join(get_args(PartnerUse))} (got {partners_when!r})."
        )

    logs = _open_all(sources, opts, vehicle=vehicle)
    roles = [classify_source(log) for log in logs]
    primary_idx = roles.index("vehicle") if "vehicle" in roles else 0
    primary = logs[primary_idx]
    others = [(log, role) for i, (log, role) in enumerate(zip(logs, roles, strict=True)) if i != primary_idx]

    warnings: list[str] = []
    name = resolve_vehicle_name(primary, requested=vehicle, calibration=record)
    forced = False
    if record is not None:
        vehicle_warnings = check_calibration_vehicle(
            record,
            log_vehicle=log_vehicle_ids(primary),
            requested=vehicle,
            force=opts.force_calibration,
            source=Path(primary.source).name,
            record=record_path or "",
        )
        forced = bool(vehicle_warnings)
        warnings.extend(vehicle_warnings)
        if forced and vehicle is None:  # another vehicle's record, forced: the log still names its own
            name = resolve_vehicle_name(primary, requested=None, calibration=None)
    cal = record if record is not None else identity_calibration(name)

    # align: every other source onto the primary's clock (flight t_s = source t_s + offset)
    alignment: list[Alignment] = [Alignment(str(primary.source), 0.0, "primary", 1.0)]
    infos: list[SourceInfo] = [
        SourceInfo(str(primary.source), primary.format, primary.sha256, 0.0, "vehicle")
    ]
    pose_sources: list[tuple[FlightLog, Alignment]] = []
    for log, role in others:
        forced_offset = _offset_for(Path(log.source), opts.offsets_s)
        found = align(primary, log, vehicle=name, forced_offset_s=forced_offset, name=str(log.source))
        alignment.append(found)
        infos.append(SourceInfo(str(log.source), log.format, log.sha256, found.offset_s, role))
        # a second vehicle log of the same vehicle, or motion capture: its streams join
        if role == "pose" and log.pose_source_note:
            # the reader's note that it read the log as a pose source is what role "pose" says
            log = dataclasses.replace(
                log,
                warnings=tuple(w for w in log.warnings if w != log.pose_source_note),
                pose_source_note="",
            )
        pose_sources.append((log, found))
    joined = join(primary, pose_sources) if pose_sources else primary
    partner_logs: list[FlightLog] = []
    if partners and (partners_when == "always" or partner_used(joined, vehicle=name)):
        for given in partners:
            # a partner only informs the kinematics: one that cannot be read or has no clock
            # shared with this vehicle's is left out, loudly
            try:
                (log,) = _open_all([given], opts)
                forced_offset = _offset_for(Path(log.source), opts.offsets_s)
                found = align(primary, log, vehicle=name, forced_offset_s=forced_offset, name=str(log.source))
            except RotequilError as err:
                label = Path(given if isinstance(given, str | PathLike) else given.source).name
                warnings.append(f"{label}: not used for the formation kinematics: {err}")
                continue
            alignment.append(found)
            infos.append(SourceInfo(str(log.source), log.format, log.sha256, found.offset_s, "partner"))
            partner_logs.append(shift(log, found.offset_s))
    if opts.require:
        _check_requirements(joined, opts.require, [Path(s) for s in (i.path for i in infos)])

    # calibrate
    calibrated = apply_to_log(joined, cal)
    main = flight_mod.primary_battery(calibrated)
    if main is not None and "current_a" in main.columns:
        covered = coverage_warning(cal, main["current_a"])
        if covered:
            warnings.append(f"{Path(primary.source).name}: {covered}")

    # kinematics -> segment -> windows (with the model comparison)
    kin = formation_kinematics(
        calibrated,
        vehicle=name,
        params=system,
        partner=partner_logs[0] if partner_logs else None,
        beta_ref_deg=opts.beta_ref_deg,
        smooth_s=opts.segmentation.smooth_s,
    )
    phases: tuple[Phase, ...]
    try:
        phases = segment(calibrated, kinematics=kin, options=opts.segmentation)
    except MissingSignalError as err:  # a bench log, a battery-only log: summarised, not segmented
        warnings.append(f"{Path(primary.source).name}: no phases and no phase windows: {err}")
        phases = ()
    warnings.extend(kin.warnings)
    windows = compute_windows(
        calibrated,
        phases,
        kinematics=kin.stream,
        options=opts.window,
        params=system,
        beta_ref_deg=opts.beta_ref_deg,
        beta_source=kin.beta_source,
        omega_ref_rad_s=0.0 if opts.mode == "static" else None,
    )
    for w in windows:
        warnings.extend(
            f"{Path(primary.source).name}: window {w.start_s:.1f}–{w.end_s:.1f} s: {x}" for x in w.warnings
        )

    summary = flight_mod.flight_summary(
        calibrated, vehicle=name, calibration=cal, record=record_path, warnings=warnings
    )
    all_warnings = tuple(summary["warnings"])
    calibrated = dataclasses.replace(calibrated, warnings=all_warnings)
    return FlightResult(
        name=opts.name or Path(primary.source).stem,
        vehicle=name,
        log=calibrated,
        sources=tuple(infos),
        calibration=cal,
        calibration_record=record_path,
        calibration_forced=forced,
        params=system,
        summary=summary,
        mode=opts.mode,
        beta_ref_deg=opts.beta_ref_deg,
        tags=dict(opts.tags),
        alignment=tuple(alignment),
        phases=tuple(phases),
        windows=tuple(windows),
        kinematics=kin,
        warnings=all_warnings,
    )


def store_flight(store: Store, result: FlightResult) -> str:
    """Write one flight to the store (the only writer): streams, sources, calibration, phases, windows.

    A result carrying a :class:`PreparedFlight` (from :func:`run_campaign`'s
    ``prepare``) has its streams written from the bytes encoded where it ran.

    Returns
    -------
    str
        The flight id.
    """
    (fid,) = store_flights(store, [result])
    return fid


def store_flights(store: Store, results: Sequence[FlightResult]) -> list[str]:
    """Write several flights to the store in one catalog transaction (:meth:`Store.put_many`).

    The same files and rows as :func:`store_flight` of each, in order; the
    batch lands whole or not at all.

    Returns
    -------
    list of str
        The flight ids, in the order of ``results``.
    """
    return store.put_many([flight_write(r) for r in results])


def flight_write(result: FlightResult) -> FlightWrite:
    """What the store writes for one flight result (:class:`~rotequil_logs.store.FlightWrite`)."""
    from .flight import calibration_summary
    from .store import FlightWrite

    calibration = {
        **calibration_summary(result.calibration, record=result.calibration_record),
        "forced": result.calibration_forced,
        "warnings": list(result.calibration.warnings),
    }
    prepared = result.prepared
    extra: Mapping[str, Any]
    if isinstance(prepared, PreparedFlight) and prepared.streams:
        extra = prepared.streams  # encoded where the flight ran: every stream, as bytes
    else:
        extra = _stored_streams(result, own=False)
    return FlightWrite(
        result.log,
        vehicle=result.vehicle,
        summary=result.to_dict(),
        tags=dict(result.tags),
        extra_streams=extra,
        name=result.name,
        mode=result.mode,
        beta_ref_deg=result.beta_ref_deg,
        sources=result.sources,
        calibration=calibration,
        phases=result.phases,
        windows=result.windows,
    )


class StoreWriter:
    """Writes flights to a store in the order given, a batch of them per catalog transaction.

    :meth:`add` queues a flight; every flight queued is committed together
    (:func:`store_flights`, one catalog transaction) once the oldest of them
    has waited ``interval_s``, at :meth:`flush` and at :meth:`close`. So a
    campaign costs one catalog commit per ``interval_s`` rather than one per
    flight, and a process killed midway keeps every batch committed before it
    (each flight whole or absent). With ``background`` a thread of this
    process writes (:meth:`add` and :meth:`flush` return at once), so the store
    is written while worker processes run later flights (the store and its
    catalog are created as the first flight arrives); start it after
    :meth:`Workers.start` (workers are forked before any thread runs).
    Without it the batches are written in the caller's thread, inside
    :meth:`add`, :meth:`flush` and :meth:`close`: where this process itself
    computes the flights a second thread would only take turns with it for the
    interpreter. Use as a context manager.

    Parameters
    ----------
    store : Store
        The store (this writer is its only user while open).
    interval_s : float
        Longest a flight waits for its commit while others keep arriving, s.
    background : bool
        Write in a thread of this process.

    Examples
    --------
    >>> import tempfile
    >>> from rotequil_logs.store import Store
    >>> with StoreWriter(Store(tempfile.mkdtemp())) as writer:
    ...     pass
    >>> writer.close()
    []
    """

    def __init__(self, store: Store, *, interval_s: float = 1.0, background: bool = True) -> None:
        import threading

        self.store = store
        self.interval_s = interval_s
        self._queue: list[FlightResult | FlightWrite] = []
        self._since = 0.0  # time.monotonic() when the oldest queued flight arrived
        self._closing = False
        self._due = False  # flush() asked for a commit now
        self._error: BaseException | None = None
        self._ids: list[str] = []
        self._cond = threading.Condition()
        self._thread: threading.Thread | None = None
        if background:
            self._thread = threading.Thread(target=self._run, name="store-writer", daemon=True)
            self._thread.start()

    def __enter__(self) -> StoreWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.close()
        else:  # the command failed already: commit what arrived, but do not hide its error
            with contextlib.suppress(Exception):
                self.close()

    def add(self, result: FlightResult | FlightWrite) -> None:
        """Queue one flight for the store (after every flight added before it).

        A :class:`~rotequil_logs.pipeline.FlightResult` is written as
        :func:`store_flight` writes it; a :class:`~rotequil_logs.store.FlightWrite` as it is.

        Raises
        ------
        StoreError
            Without ``background``: the batch this flight completed could not be written.
        """
        import time

        with self._cond:
            if self._closing:
                raise RuntimeError("StoreWriter.add after close")
            if not self._queue:
                self._since = time.monotonic()
            self._queue.append(result)
            self._cond.notify()
        if self._thread is None:
            self._write_due()

    def flush(self) -> None:
        """Commit what is queued now, without waiting for ``interval_s``.

        Raises
        ------
        StoreError
            Without ``background``: the batch could not be written.
        """
        with self._cond:
            self._due = bool(self._queue)
            self._cond.notify()
        if self._thread is None:
            self._write_due()

    def close(self) -> list[str]:
        """Commit what is queued, end the thread; the ids of every flight written, in order.

        Raises
        ------
        StoreError
            A batch could not be written (the flights after it were not written either).
        """
        with self._cond:
            self._closing = True
            self._cond.notify()
        if self._thread is not None:
            self._thread.join()
        else:
            self._write_due()
        if self._error is not None:
            raise self._error
        return list(self._ids)

    def _take(self) -> tuple[list[FlightResult | FlightWrite] | None, float | None]:
        """The batch due now (or None) and how long until the queued one is due (None: no deadline)."""
        import time

        with self._cond:
            if self._error is not None or not self._queue:
                return None, None
            wait = self._since + self.interval_s - time.monotonic()
            if self._closing or self._due or wait <= 0:
                batch, self._queue, self._due = self._queue, [], False
                return batch, None
            return None, wait

    def _write(self, batch: list[FlightResult | FlightWrite]) -> bool:
        """Commit one batch; False (the error kept for :meth:`close`) when it failed."""
        try:
            writes = [flight_write(x) if isinstance(x, FlightResult) else x for x in batch]
            self._ids.extend(self.store.put_many(writes))
        except Exception as err:
            with self._cond:
                self._error = err
                self._queue.clear()
            return False
        return True

    def _write_due(self) -> None:
        """Without a thread: commit the batch that is due, if one is (a failed one is raised)."""
        batch, _ = self._take()
        if batch is not None and not self._write(batch):
            assert self._error is not None
            raise self._error

    def _run(self) -> None:
        import duckdb  # noqa: F401  (imported here, off the caller's thread, before the first batch)

        created = False
        while True:
            with self._cond:  # a re-entrant lock: _take takes it again
                while (taken := self._take())[0] is None:
                    if self._closing and not self._queue:
                        return
                    if self._queue and not created:
                        break  # a first flight came: create the store while more come
                    self._cond.wait(taken[1])
            if taken[0] is None:
                created = True
                try:
                    self.store.create()
                except Exception as err:
                    with self._cond:
                        self._error = err
                        self._queue.clear()
                    return
                continue
            created = True
            if not self._write(taken[0]):
                return


def _stored_streams(result: FlightResult, *, own: bool = True) -> dict[str, Any]:
    """The streams :func:`store_flight` writes: the log's (unless not ``own``) and the kinematics stream."""
    streams: dict[str, Any] = dict(result.log.streams) if own else {}
    if result.kinematics is not None and getattr(result.kinematics, "stream", None) is not None:
        streams["kinematics"] = result.kinematics.stream
    return streams


def _formation_name(groups: Sequence[Sequence[FlightLog]], names: Sequence[str]) -> str:
    """``rot_b60`` for ``rot_b60_quad1.ulg`` + ``rot_b60_quad2.ulg``: the stems without the vehicle names."""
    stems = {Path(g[0].source).stem.replace(n, "").strip("_-. ") for g, n in zip(groups, names, strict=True)}
    if len(stems) == 1 and (stem := stems.pop()):
        # "cf3_02" + "cf9_02" leave only the take number: keep the vehicles in the name
        return stem if len(stem) >= 4 else f"{'+'.join(names)}_{stem}"
    return "+".join(Path(g[0].source).stem for g in groups)


def ingest_logs(
    paths: Sequence[SourceLike],
    *,
    vehicle: str | None = None,
    calibration: SourceLike | None = None,
    params: SystemParams | None = None,
    options: ProcessOptions | None = None,
    one_flight: bool = False,
    jobs: int = 1,
) -> IngestResult:
    """Process the logs ``ingest`` was given, each flight alone.

    Each log carrying the vehicle's own data (battery, attitude, position) is
    one vehicle's flight; a pose-only source (motion capture) joins every such
    flight (its clock is aligned onto each). Vehicle logs of different
    vehicles given together are one formation flight: each vehicle's result
    has the others as partners (aligned, for the kinematics) and the flight's
    name is their common stem. With ``one_flight`` every source goes into one
    flight (``--flight NAME``).

    Parameters
    ----------
    paths : sequence of path
        The logs.
    vehicle, calibration, params, options
        As for :func:`process_flight`.
    one_flight : bool
        Put every source into one flight.
    jobs : int
        Worker processes reading the logs and processing the flights (1: this
        process). The results are the same, in the same order.

    Returns
    -------
    IngestResult
        The flights that succeeded and ``{source, error}`` for each that did not.
    """
    from .errors import ConfigError

    if jobs < 1:
        raise ConfigError(f"jobs must be at least 1 (got {jobs}).")
    opts = options or ProcessOptions()
    with Workers(jobs if len(paths) > 1 else 1, preload=FLIGHT_MODULES).start() as workers:
        return _ingest(workers, paths, vehicle, calibration, params, opts, one_flight)


def _ingest(
    workers: Workers,
    paths: Sequence[SourceLike],
    vehicle: str | None,
    calibration: SourceLike | None,
    params: SystemParams | None,
    opts: ProcessOptions,
    one_flight: bool,
) -> IngestResult:
    """:func:`ingest_logs` on an open pool: the logs opened, grouped into flights, each processed."""
    opened: list[FlightLog] = []
    errors: list[FlightError] = []
    outs = workers.map(_open_one, [(Path(p), vehicle, opts.mapping) for p in paths])
    for out in outs:
        if isinstance(out, FlightError):
            errors.append(out)
        else:
            opened.append(out)
    groups: list[list[FlightLog]]
    if one_flight:
        groups = [opened] if opened else []
    else:
        own = [log for log in opened if classify_source(log) == "vehicle"]
        pose = [log for log in opened if classify_source(log) == "pose"]
        groups = [[log, *pose] for log in own] if own else [[log] for log in pose]
    # several vehicles' own logs given together, each naming another vehicle: one formation flight
    names = [resolve_vehicle_name(g[0], requested=vehicle, calibration=None) for g in groups]
    formation = not one_flight and len(groups) > 1 and len(set(names)) == len(names)
    flight_name = opts.name or (_formation_name(groups, names) if formation else None)
    flights: list[FlightResult] = []
    this = dataclasses.replace(opts, name=flight_name) if flight_name else opts
    work = [
        (
            group,
            vehicle,
            calibration,
            params,
            this,
            [g[0] for j, g in enumerate(groups) if j != i] if formation else [],
        )
        for i, group in enumerate(groups)
    ]
    results = workers.map(_process_one, work)
    for res in results:
        if isinstance(res, FlightError):
            errors.append(res)
        else:
            flights.append(res)
    return IngestResult(tuple(flights), tuple(errors))


def _open_one(path: Path, vehicle: str | None, mapping: Any) -> FlightLog | FlightError:
    from .ingest import open_log

    try:
        return open_log(path, vehicle=vehicle, mapping=mapping)
    except RotequilError as err:
        return FlightError(str(path), str(err))


def _process_one(
    group: list[FlightLog],
    vehicle: str | None,
    calibration: SourceLike | None,
    params: SystemParams | None,
    options: ProcessOptions,
    partners: list[FlightLog],
) -> FlightResult | FlightError:
    try:
        return process_flight(
            group, vehicle=vehicle, calibration=calibration, params=params, options=options, partners=partners
        )
    except RotequilError as err:
        return FlightError(", ".join(str(g.source) for g in group), str(err))


# ---------------------------------------------------------------------------------------------
# campaigns


@dataclass(frozen=True)
class CampaignRow:
    """Static versus rotating at one tether angle: the campaign table's row (DESIGN.md).

    Powers are the mean propulsion power of the group's windows (every vehicle's
    hover windows of every flight at this β), W; ``saving_pct`` is
    ``100 (static − rotating) / static`` with its 95 % interval and the p-value
    of "no difference" (:func:`rotequil_logs.comparison.compare_windows`);
    ``model_saving_pct`` is the actuator-disk model's saving at this β and ω*.
    A side without windows leaves the comparison ``None``.
    """

    beta_deg: float
    static_power_w: float | None
    static_std_error_w: float | None
    rotating_power_w: float | None
    rotating_std_error_w: float | None
    saving_pct: float | None
    saving_ci95_pct: tuple[float, float] | None
    p_value: float | None
    model_static_power_w: float
    model_rotating_power_w: float
    model_saving_pct: float
    n_static: int
    n_rotating: int
    method: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON form (intervals as lists)."""
        d = dataclasses.asdict(self)
        d["saving_ci95_pct"] = list(self.saving_ci95_pct) if self.saving_ci95_pct is not None else None
        return d


@dataclass(frozen=True)
class CampaignResult:
    """A whole campaign: every flight processed, the per-β comparison and the η fit.

    Attributes
    ----------
    name : str
        The campaign's name (``[campaign] name``).
    flights : tuple of FlightResult
        One per vehicle and flight that succeeded.
    errors : tuple of FlightError
        One per vehicle and flight that failed (the others go on).
    rows : tuple of CampaignRow
        Static versus rotating per tether angle.
    eta, eta_ci95 : float or None, tuple or None
        Power-train efficiency fitted over every window (measured = model / η).
    drag_k : float or None
        Airframe drag coefficient k (measured = (model + k v³) / η), where the
        joint fit is well posed (rotating windows at several speeds).
    params : SystemParams
        The system the model used.
    warnings : tuple of str
        Campaign-level warnings (a fit that could not be made, and why).
    """

    name: str
    flights: tuple[FlightResult, ...]
    errors: tuple[FlightError, ...]
    rows: tuple[CampaignRow, ...]
    eta: float | None
    eta_ci95: tuple[float, float] | None
    drag_k: float | None
    params: SystemParams
    warnings: tuple[str, ...] = ()

    def campaign_dict(self) -> dict[str, Any]:
        """The ``campaign`` document of ``run --json``."""
        return {
            "name": self.name,
            "rows": [r.to_dict() for r in self.rows],
            "eta": self.eta,
            "eta_ci95": list(self.eta_ci95) if self.eta_ci95 is not None else None,
            "drag_k": self.drag_k,
            "system": self.params.to_dict(),
            "warnings": list(self.warnings),
        }


#: Called as ``progress(step, done, total)`` while a campaign runs.
Progress = Callable[[str, int, int], None]


def campaign_tasks(config: PipelineConfig) -> list[tuple[str, str, list[Path]]]:
    """Every (flight name, vehicle, sources) a pipeline asks for, in the file's order."""
    return [(f.name, v, f.sources(v)) for f in config.flights for v in f.vehicles]


def campaign_options(config: PipelineConfig, flight_name: str) -> ProcessOptions:
    """How a pipeline's flight is processed: its β, mode, name, offsets and tags, the pipeline's tables."""
    flight = next(f for f in config.flights if f.name == flight_name)
    return ProcessOptions(
        beta_ref_deg=flight.beta_deg,
        mode=flight.mode,
        name=flight.name,
        offsets_s=dict(flight.offsets),
        tags=dict(flight.tags),
        segmentation=config.segmentation,
        window=config.window,
    )


def campaign_partners(config: PipelineConfig, flight_name: str, vehicle: str) -> list[Path]:
    """The formation partners of ``vehicle`` in a pipeline's flight: the other vehicles' own logs.

    Every other vehicle's ``[flights.logs]`` entry, in the file's order (the
    ``shared`` sources are not partners: every vehicle sees them already).
    """
    flight = next(f for f in config.flights if f.name == flight_name)
    return [p for other in flight.vehicles if other != vehicle for p in flight.logs[other]]


def process_campaign_flight(config: PipelineConfig, flight_name: str, vehicle: str) -> FlightResult:
    """Process one vehicle's flight of a pipeline (what a worker runs).

    The vehicle's own logs and the flight's shared ones are its sources; the
    other vehicles' own logs (:func:`campaign_partners`) are its formation
    partners, as ``ingest`` of the same logs makes them, read only where the
    kinematics uses one (``partners_when="needed"`` of :func:`process_flight`:
    no source sees the payload), so a flight with motion capture of the
    payload costs no partner reads and its result is unchanged by them.
    """
    flight = next(f for f in config.flights if f.name == flight_name)
    return process_flight(
        flight.sources(vehicle),
        vehicle=vehicle,
        calibration=config.vehicle(vehicle).calibration,
        params=config.params,
        options=campaign_options(config, flight_name),
        partners=campaign_partners(config, flight_name, vehicle),
        partners_when="needed",
    )


#: Where the flights of a campaign run: worker processes on this machine, or a Dask cluster.
Executor = Literal["process", "dask"]

#: Called as ``on_result(index, result)`` for each flight that succeeded, in the pipeline's order.
OnResult = Callable[[int, "FlightResult"], None]

#: Modules a flight's processing imports: :class:`Workers` imports them before it forks its
#: processes, so that each inherits them (and their memory, shared) instead of importing them
#: again; a command that processes flights imports them anyway. A flight imports no scipy (its
#: window intervals use :mod:`rotequil_logs._student_t`): only the campaign fits do. numpy's
#: ``fft`` (the clock alignment) and ``ma`` are imported by numpy on first use, and
#: ``importlib.resources``' readers by the first packaged mapping read.
FLIGHT_MODULES: tuple[str, ...] = (
    "numpy.fft",
    "numpy.ma",
    "importlib.readers",
    "importlib.resources.readers",
    "rotequil_logs.ingest",
    "rotequil_logs.ingest.mapping",
    "rotequil_logs.calibration",
    "rotequil_logs.calibration.align",
    "rotequil_logs.flight",
    "rotequil_logs.kinematics",
    "rotequil_logs.segment",
    "rotequil_logs.timeline",
    "rotequil_logs.windows",
    "rotequil_logs.stats",
)


#: Modules the campaign fits (:func:`campaign_result`) import: :func:`run_campaign` imports them
#: while worker processes run the flights, instead of after them with the workers idle. They
#: import no scipy: the fits are closed-form and their Student-t quantiles come from
#: :mod:`rotequil_logs._student_t`.
FIT_MODULES: tuple[str, ...] = (
    "rotequil_logs.comparison",
    "rotequil_logs.model",
)


#: What the workers of ``run`` import besides a flight's modules: :func:`prepare_flight` (the
#: store's Parquet encoding, the report's display traces) and the report's figures.
PREPARE_MODULES: tuple[str, ...] = (
    "pyarrow.parquet",
    "rotequil_logs.store",
    "rotequil_logs.report.build",
    "rotequil_logs.report.campaign",
    "rotequil_logs.report.figures",
)


#: What each format's reader imports as it reads (:func:`campaign_modules`): its adapter, its
#: fast path and the library it keeps as the reference (and for what the fast path leaves to it).
READER_MODULES: Mapping[str, tuple[str, ...]] = {
    "ulog": ("rotequil_logs.ingest.ulog", "rotequil_logs.ingest.fast.ulog", "pyulog"),
    "dataflash": (
        "rotequil_logs.ingest.dataflash",
        "rotequil_logs.ingest.fast.dataflash",
        "pymavlink.DFReader",
    ),
    "tlog": ("rotequil_logs.ingest.tlog", "rotequil_logs.ingest.fast.tlog", "pymavlink.mavutil"),
    "mcap": (
        "rotequil_logs.ingest.mcap",
        "rotequil_logs.ingest.fast.mcap",
        "mcap.reader",
        "rosbags.typesys",
        "lz4.frame",
    ),
    "ros1": (
        "rotequil_logs.ingest.rosbag",
        "rotequil_logs.ingest.fast.rosbag1",
        "rosbags.rosbag1",
        "rosbags.typesys",
        "rosbags.typesys.stores.empty",
        "lz4.frame",
    ),
    "ros2": (
        "rotequil_logs.ingest.rosbag",
        "rotequil_logs.ingest.fast.ros2",
        "rosbags.rosbag2",
        "rosbags.typesys",
    ),
    "crazyflie": ("rotequil_logs.ingest.crazyflie",),
}


def campaign_modules(config: PipelineConfig) -> tuple[str, ...]:
    """:data:`FLIGHT_MODULES` and the reader modules (:data:`READER_MODULES`) of the formats a pipeline's logs are in.

    Formats are sniffed from each log's first bytes (a log that cannot be
    sniffed is left to its flight, which reports it); libraries that are not
    installed are left out.
    """
    import importlib.util

    from .ingest import guess_format

    formats: set[str] = set()
    for _name, _vehicle, sources in campaign_tasks(config):
        for path in sources:
            try:
                formats.add(guess_format(path))
            except RotequilError:
                continue
    libraries = dict.fromkeys(m for f in sorted(formats) for m in READER_MODULES.get(f, ()))
    found = [m for m in libraries if importlib.util.find_spec(m.split(".")[0]) is not None]
    return (*FLIGHT_MODULES, *found)


class Workers:
    """Worker processes started once and used for every parallel step of a command.

    With ``jobs`` = 1 every task runs here, at :meth:`submit`. Otherwise a
    :class:`~concurrent.futures.ProcessPoolExecutor` of ``jobs`` processes,
    forked where the platform can (Linux): the modules in ``preload`` are
    imported first, so every worker inherits them. Use as a context manager
    (the processes end with it).

    Parameters
    ----------
    jobs : int
        Worker processes (1: none, every task runs in this process).
    preload : sequence of str
        Modules to import before the workers start.

    Raises
    ------
    ConfigError
        ``jobs`` < 1.

    Examples
    --------
    >>> with Workers(1) as workers:
    ...     workers.map(pow, [(2, 3), (3, 2)])
    [8, 9]
    """

    def __init__(self, jobs: int = 1, *, preload: Sequence[str] = ()) -> None:
        from .errors import ConfigError

        if jobs < 1:
            raise ConfigError(f"jobs must be at least 1 (got {jobs}).")
        self.jobs = jobs
        self._preload = tuple(preload)
        self._pool: Any = None

    def __enter__(self) -> Workers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """End the worker processes (pending tasks are cancelled)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def start(self) -> Workers:
        """Import ``preload`` and fork the workers now (else at the first :meth:`submit`).

        Starting before any thread does (a progress bar's, a database's)
        keeps the forked workers free of another thread's held locks.
        """
        if self.jobs > 1:
            self._executor()
        return self

    def _executor(self) -> Any:
        if self._pool is None:
            import gc
            import importlib
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            for name in self._preload:
                # an optimisation only: what cannot be imported here fails (and says why) where it is used
                with contextlib.suppress(ImportError):
                    importlib.import_module(name)
            methods = multiprocessing.get_all_start_methods()
            context = multiprocessing.get_context("fork" if "fork" in methods else None)
            pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=context)
            # fork every worker now, with this process's objects out of the collector's reach: a
            # collection in a worker then never writes to (and so copies) the pages they share
            gc.freeze()
            try:
                pool.submit(int).result()
            finally:
                gc.unfreeze()
            self._pool = pool
        return self._pool

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        """``fn(*args)`` in a worker (here when ``jobs`` = 1, done on return); a Future of its value."""
        if self.jobs == 1:
            from concurrent.futures import Future

            done: Future[Any] = Future()
            try:
                done.set_result(fn(*args))
            except BaseException as err:  # delivered by .result(), as a worker's would be
                done.set_exception(err)
            return done
        future: Future[Any] = self._executor().submit(fn, *args)
        return future

    def map(self, fn: Callable[..., Any], args: Sequence[tuple[Any, ...]]) -> list[Any]:
        """``[fn(*a) for a in args]`` over the workers, results in order."""
        futures = [self.submit(fn, *a) for a in args]
        try:
            return [f.result() for f in futures]
        except BaseException:
            for f in futures:
                f.cancel()
            raise


@dataclass(frozen=True)
class PreparedFlight:
    """What a worker makes of a whole flight result for the store and the report, so the caller need not.

    Attributes
    ----------
    streams : Mapping[str, EncodedStream]
        Every stream :func:`store_flight` writes (the log's and the
        kinematics), already encoded as its Parquet file's bytes.
    traces : Mapping[str, Trace] or None
        The report's timeline traces (:func:`rotequil_logs.report.build.vehicle_traces`),
        reduced for display to ``display_points`` points each; None when not asked for.
    """

    streams: Mapping[str, Any] = field(default_factory=dict)
    traces: Mapping[Any, Any] | None = None


def prepare_flight(
    result: FlightResult, *, store: bool = True, display_points: int | None = None
) -> PreparedFlight:
    """The store's Parquet bytes and the report's display traces of one flight (what a worker runs).

    Parameters
    ----------
    result : FlightResult
        A whole result (with its log's streams).
    store : bool
        Encode the streams :func:`store_flight` writes.
    display_points : int, optional
        Reduce the report's timeline traces to this many points for display
        (:attr:`rotequil_logs.report.data.ReportData.max_points`); None: no traces.

    Returns
    -------
    PreparedFlight
    """
    streams: dict[str, Any] = {}
    if store:
        from .store import EncodedStream

        streams = {name: EncodedStream.encode(s) for name, s in _stored_streams(result).items()}
    traces = None
    if display_points is not None:
        from .report.build import vehicle_traces

        traces = {k: t.for_display(display_points) for k, t in vehicle_traces(result).items()}
    return PreparedFlight(streams=streams, traces=traces)


def lean_result(result: FlightResult) -> FlightResult:
    """``result`` without its full-rate data (the log's streams, the kinematics stream): cheap to send back.

    Everything else (summary, sources, phases, windows, warnings, what
    :attr:`FlightResult.prepared` holds) is kept, so ``to_dict()`` is unchanged.
    """
    kin = result.kinematics
    if kin is not None and getattr(kin, "stream", None) is not None:
        kin = dataclasses.replace(kin, stream=None)
    return dataclasses.replace(result, log=dataclasses.replace(result.log, streams={}), kinematics=kin)


def _campaign_task(
    config: PipelineConfig,
    name: str,
    vehicle: str,
    prepare: Callable[[FlightResult], Any] | None = None,
    keep_logs: bool = True,
) -> FlightResult | str:
    """What a worker runs: the flight's result (prepared, lean if asked), or the error that stopped it."""
    try:
        result = process_campaign_flight(config, name, vehicle)
    except RotequilError as err:
        return str(err)
    if prepare is not None:
        result = dataclasses.replace(result, prepared=prepare(result))
    return result if keep_logs else lean_result(result)


def run_campaign(
    config: PipelineConfig,
    *,
    jobs: int = 1,
    executor: Executor = "process",
    scheduler: Any = None,
    progress: Progress | None = None,
    workers: Workers | None = None,
    prepare: Callable[[FlightResult], Any] | None = None,
    keep_logs: bool = True,
    on_result: OnResult | None = None,
    meanwhile: Callable[[], object] | None = None,
) -> CampaignResult:
    """Process every flight of a pipeline, each alone, then the campaign fits.

    Flights are independent: with ``jobs`` > 1 they run in worker processes,
    with ``executor="dask"`` on a Dask distributed cluster. Workers read and
    analyse; the results come back here in the pipeline's order (the same
    :class:`CampaignResult` as with ``jobs=1``), and only the caller writes a
    store.

    Parameters
    ----------
    config : PipelineConfig
        A validated pipeline (:func:`rotequil_logs.config.load_pipeline`).
    jobs : int
        Worker processes (``process``), or workers of the local cluster
        started when ``executor="dask"`` has no ``scheduler``. 1: in this process.
    executor : {"process", "dask"}
        ``dask`` needs the extra ``rotequil-logs[dask]``; every worker must see
        the pipeline's log and calibration paths (a shared file system).
    scheduler : str or distributed.Client, optional
        With ``dask``: the scheduler's address (``tcp://host:8786``) or a
        connected client; None starts a ``LocalCluster`` of ``jobs`` workers.
    progress : callable, optional
        ``progress(step, done, total)`` as flights finish.
    workers : Workers, optional
        With ``process``: an open pool to use (and leave open, for the
        command's next steps) instead of starting ``jobs`` processes.
    prepare : callable, optional
        ``prepare(result)`` runs where each flight ran, on its whole result;
        its value comes back as :attr:`FlightResult.prepared` (e.g.
        :func:`prepare_flight`: the store's Parquet bytes and the report's traces).
        Must be picklable (a module-level function or a ``functools.partial`` of one).
    keep_logs : bool
        False: results come back as :func:`lean_result` (no full-rate streams).
    on_result : callable, optional
        ``on_result(index, result)`` for each flight that succeeded, in the
        pipeline's order, as soon as it and every flight before it are done
        (e.g. :func:`store_flight`: the store written while later flights run).
        With worker processes, what it submits to ``workers`` runs before the
        flights not yet handed out: a worker has at most one more flight
        queued than it runs, so such tasks are not left for the end.
    meanwhile : callable, optional
        With worker processes: called once (no arguments) as soon as the
        first flights are handed to them, for work this process would
        otherwise do after the flights (e.g. loading the report's page).
        Not called when the flights run in this process or on Dask.

    Returns
    -------
    CampaignResult

    Raises
    ------
    ConfigError
        ``jobs`` < 1, an unknown executor, or Dask not installed / scheduler unreachable.
    """
    from .errors import ConfigError

    if jobs < 1:
        raise ConfigError(f"jobs must be at least 1 (got {jobs}).")
    if executor not in get_args(Executor):
        raise ConfigError(f"unknown executor {executor!r}; choose one of {', '.join(get_args(Executor))}.")
    tasks = campaign_tasks(config)
    total = len(tasks)
    outcomes: list[FlightResult | str | None] = [None] * total
    delivered = 0

    def done(i: int, n_done: int, *, show: bool = True) -> None:
        nonlocal delivered
        if progress is not None and show:
            progress(f"{tasks[i][0]} {tasks[i][1]}", n_done, total)
        while delivered < total and outcomes[delivered] is not None:
            out = outcomes[delivered]
            if on_result is not None and isinstance(out, FlightResult):
                on_result(delivered, out)
            delivered += 1

    args = [(config, n, v, prepare, keep_logs) for n, v, _s in tasks]
    if executor == "dask":
        _run_dask(args, outcomes, jobs=jobs, scheduler=scheduler, done=done)
    else:
        pool = workers if workers is not None else Workers(jobs, preload=FLIGHT_MODULES)
        try:
            if pool.jobs == 1 or total <= 1:
                for i, a in enumerate(args):
                    if progress is not None:
                        progress(f"{tasks[i][0]} {tasks[i][1]}", i, total)
                    outcomes[i] = _campaign_task(*a)
                    done(i, i + 1, show=False)
            else:
                import importlib
                from concurrent.futures import FIRST_COMPLETED, wait

                # flights are handed out as workers free up (one queued beyond the workers), so
                # that what on_result submits (a flight's figure) runs before the later flights
                todo = list(enumerate(args))[::-1]
                running: dict[Future[Any], int] = {}

                def hand_out() -> None:
                    while todo and len(running) <= pool.jobs:
                        i, a = todo.pop()
                        running[pool.submit(_campaign_task, *a)] = i

                hand_out()
                # while the workers run the flights: what the fits afterwards need, imported here
                for module in FIT_MODULES:
                    importlib.import_module(module)
                if meanwhile is not None:
                    meanwhile()
                n_done = 0
                while running:
                    finished, _ = wait(running, return_when=FIRST_COMPLETED)
                    for fut in sorted(finished, key=running.__getitem__):
                        i = running.pop(fut)
                        n_done += 1
                        outcomes[i] = fut.result()
                        done(i, n_done)
                    hand_out()
        finally:
            if workers is None:
                pool.close()
    flights: list[FlightResult] = []
    errors: list[FlightError] = []
    for (name, vehicle, sources), out in zip(tasks, outcomes, strict=True):
        if isinstance(out, FlightResult):
            flights.append(out)
        else:
            errors.append(FlightError(f"{name}/{vehicle}: {', '.join(str(s) for s in sources)}", str(out)))
    if progress is not None:
        progress("campaign fits", total, total)
    return campaign_result(config.campaign.name, flights, errors, params=config.params)


def _run_dask(
    args: Sequence[tuple[Any, ...]],
    outcomes: list[FlightResult | str | None],
    *,
    jobs: int,
    scheduler: Any,
    done: Callable[[int, int], None],
) -> None:
    """Run the campaign's flights (:func:`_campaign_task` of each ``args``) on a Dask cluster, in task order."""
    from .errors import ConfigError

    try:
        import distributed
    except ImportError as err:
        raise ConfigError(
            "executor 'dask' needs Dask distributed; install it with pip install 'rotequil-logs[dask]'."
        ) from err
    dist: Any = distributed  # partly typed: used through Any
    client_type, local_cluster, as_completed = dist.Client, dist.LocalCluster, dist.as_completed
    cluster = None
    if isinstance(scheduler, client_type):
        client, own = scheduler, False
    else:
        try:
            if scheduler is None:
                cluster = local_cluster(
                    n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None
                )
                client = client_type(cluster)
            else:
                client = client_type(str(scheduler), timeout="10s")
        except (OSError, TimeoutError) as err:
            raise ConfigError(
                f"cannot reach the Dask scheduler {scheduler!r} ({err}); check the address (tcp://host:8786)."
            ) from err
        own = True
    try:
        futures = [client.submit(_campaign_task, *a, pure=False) for a in args]
        index = {f.key: i for i, f in enumerate(futures)}
        for k, fut in enumerate(as_completed(futures), start=1):
            outcomes[index[fut.key]] = fut.result()
            done(index[fut.key], k)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


def campaign_result(
    name: str,
    flights: Sequence[FlightResult],
    errors: Sequence[FlightError] = (),
    *,
    params: SystemParams,
) -> CampaignResult:
    """The campaign fits over processed flights: per-β static vs rotating, η (and k) over all windows.

    Flights are grouped by their declared tether angle (``beta_deg`` of the
    pipeline, else the mean measured β of their windows, rounded to 0.1°) and
    mode. A fit that cannot be made (too few windows, a missing side) leaves
    its values ``None`` and says why in ``warnings``.
    """
    from .comparison import compare_windows, to_measured_window
    from .errors import ModelDomainError
    from .model import fit_efficiency, fit_efficiency_and_drag, power_analysis

    warnings: list[str] = []
    groups: dict[float, dict[str, list[Window]]] = {}
    measured = []
    for f in flights:
        usable = [w for w in f.windows if w.power_mean_w is not None and w.power_ci95_w is not None]
        if not usable:
            continue
        beta = f.beta_ref_deg
        if beta is None:
            betas = [w.beta_mean_deg for w in usable if w.beta_mean_deg is not None]
            if not betas:
                warnings.append(f"{f.name}/{f.vehicle}: no tether angle (declared or measured); left out.")
                continue
            beta = sum(betas) / len(betas)
        key = round(float(beta), 1)
        mode = f.mode or ("rotating" if any((w.omega_mean_rad_s or 0.0) > 0.3 for w in usable) else "static")
        groups.setdefault(key, {"static": [], "rotating": []})[mode].extend(usable)
        for w in usable:
            try:
                measured.append(
                    to_measured_window(
                        w, omega_ref_rad_s=0.0 if mode == "static" else None, label=f"{f.name}/{f.vehicle}"
                    )
                )
            except RotequilError as err:
                warnings.append(f"{f.name}/{f.vehicle}: {err}")

    rows: list[CampaignRow] = []
    for beta in sorted(groups):
        static, rotating = groups[beta]["static"], groups[beta]["rotating"]
        model = power_analysis([beta], params=params)
        m_static = float(model.power_static_w[0])
        m_rot = float(model.power_rotating_w[0])
        common: dict[str, Any] = {
            "model_static_power_w": m_static,
            "model_rotating_power_w": m_rot,
            "model_saving_pct": float(model.saving_pct[0]),
        }
        if static and rotating:
            s = compare_windows(static, rotating)
            rows.append(
                CampaignRow(
                    static_power_w=s.static.mean_w,
                    static_std_error_w=s.static.std_error_w,
                    rotating_power_w=s.rotating.mean_w,
                    rotating_std_error_w=s.rotating.std_error_w,
                    saving_pct=s.saving_pct,
                    saving_ci95_pct=s.saving_ci95_pct,
                    p_value=s.p_value,
                    method=s.method,
                    beta_deg=beta,
                    n_static=len(static),
                    n_rotating=len(rotating),
                    **common,
                )
            )
        else:
            from .comparison import group_mean

            side = group_mean(static or rotating)
            missing = "rotating" if static else "static"
            warnings.append(f"β {beta:g}°: no {missing} windows, so no saving can be computed.")
            rows.append(
                CampaignRow(
                    static_power_w=side.mean_w if static else None,
                    static_std_error_w=side.std_error_w if static else None,
                    rotating_power_w=side.mean_w if rotating else None,
                    rotating_std_error_w=side.std_error_w if rotating else None,
                    saving_pct=None,
                    saving_ci95_pct=None,
                    p_value=None,
                    beta_deg=beta,
                    n_static=len(static),
                    n_rotating=len(rotating),
                    **common,
                )
            )

    eta: float | None = None
    eta_ci: tuple[float, float] | None = None
    drag_k: float | None = None
    if len(measured) >= 2:
        try:
            fit = fit_efficiency(measured, params=params)
            eta, eta_ci = fit.efficiency, (float(fit.efficiency_ci[0]), float(fit.efficiency_ci[1]))
        except ModelDomainError as err:
            warnings.append(f"η fit: {err}")
        try:
            joint = fit_efficiency_and_drag(measured, params=params)
            drag_k = joint.drag_coeff_kg_m
        except ModelDomainError as err:
            warnings.append(f"drag fit: {err}")
    else:
        warnings.append(f"η fit: needs at least two windows with power, β and ω; there are {len(measured)}.")
    return CampaignResult(
        name=name,
        flights=tuple(flights),
        errors=tuple(errors),
        rows=tuple(rows),
        eta=eta,
        eta_ci95=eta_ci,
        drag_k=drag_k,
        params=params,
        warnings=tuple(warnings),
    )
