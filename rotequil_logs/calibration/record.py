"""The calibration record: a versioned JSON file per vehicle.

``calibration/quad1.json`` holds what ``rotequil-logs calibrate`` measured on
the bench: the affine map ``current_true_a = slope × current_a + offset_a``
with 95 % confidence intervals, the plateaus it was fitted on, the idle
(motors-stopped) power, the clock offset between the bench log and the
supply, the warnings raised, and where the data came from (path + SHA-256).

The JSON layout is :data:`SCHEMA_VERSION`; a reader refuses a record from a
newer schema and names the version. Keys present only for readers
(``n_plateaus``, ``residuals_a``, ``duration_s``) are derived and ignored on
load, so ``Calibration.from_dict(c.to_dict()) == c`` exactly.

Examples
--------
>>> c = Calibration(vehicle="quad1", slope=0.95, offset_a=0.2)
>>> Calibration.from_dict(c.to_dict()) == c
True
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from os import PathLike
from pathlib import Path
from typing import Any

from ..atomic import write_text_atomic
from ..errors import CalibrationError, InputFileError
from ..ingest.base import check_regular_file

__all__ = ["SCHEMA_VERSION", "Calibration", "PlateauRecord", "SourceFile"]

#: Version of the JSON layout written by :meth:`Calibration.to_dict`.
SCHEMA_VERSION = 1

#: A calibration record larger than this is not one (they are a few kB).
MAX_RECORD_BYTES = 16 << 20


@dataclass(frozen=True, slots=True)
class SourceFile:
    """A file a calibration was measured from.

    Attributes
    ----------
    role : str
        ``"bench_log"`` (the reported current) or ``"psu_csv"`` (the truth).
    path : str
        The path as the user gave it.
    sha256 : str
        SHA-256 of its bytes (hex).
    """

    role: str
    path: str
    sha256: str


@dataclass(frozen=True, slots=True)
class PlateauRecord:
    """One steady plateau seen by both sources: one point of the fit.

    Attributes
    ----------
    start_s, end_s : float
        Interval on the bench log's clock, s.
    reported_a : float
        Time-weighted mean of the log's reported current, A.
    true_a : float
        Time-weighted mean of the supply's current, A.
    reported_std_a, true_std_a : float
        Sample standard deviations within the plateau, A.
    n_reported, n_true : int
        Samples of each source in the plateau.
    voltage_v : float
        Mean supply voltage, V (NaN-free; the log's voltage when the supply
        has none).
    power_w : float
        Time-weighted mean of the supply's V·I, W.
    residual_a : float
        ``true_a − (slope × reported_a + offset_a)``, A.
    used : bool
        In the fit (False: rejected as an outlier).
    idle : bool
        A motors-stopped plateau, used for the idle power.
    """

    start_s: float
    end_s: float
    reported_a: float
    true_a: float
    reported_std_a: float = 0.0
    true_std_a: float = 0.0
    n_reported: int = 0
    n_true: int = 0
    voltage_v: float = 0.0
    power_w: float = 0.0
    residual_a: float = 0.0
    used: bool = True
    idle: bool = False

    @property
    def duration_s(self) -> float:
        """``end_s − start_s``, s."""
        return self.end_s - self.start_s


Range = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Calibration:
    """A bench calibration of one vehicle's current sensor, with its idle power.

    Attributes
    ----------
    vehicle : str
        Vehicle name (``quad1``).
    slope : float
        Gain of ``current_true_a = slope × current_a + offset_a`` (A/A).
    offset_a : float
        Offset of the map, A.
    slope_ci95, offset_ci95_a : (float, float) or None
        95 % confidence intervals (t distribution), A/A and A.
    r2 : float or None
        Coefficient of determination of the fit on the used plateaus.
    covariance : (float, float, float) or None
        ``(var slope, var offset, cov slope-offset)`` of the estimates.
    dof : int
        Residual degrees of freedom of the fit.
    residual_std_a : float or None
        Residual standard error of the fit, A.
    plateaus : tuple of PlateauRecord
        Every paired plateau, in time order, used or not.
    idle_power_w : float
        Power drawn with the motors stopped (flight controller + ESCs), W;
        subtracted to give propulsion power.
    idle_power_std_w : float or None
        Standard deviation of the supply's V·I samples on the idle plateaus, W.
    idle_power_ci95_w : (float, float) or None
        95 % confidence interval of the idle power, W.
    idle_current_a : float or None
        Mean supply current on the idle plateaus, A.
    idle_source : str
        How the idle plateaus were chosen (``lowest plateau``, ``disarmed``).
    clock_offset_s : float
        ``log_time_s = psu_time_s + clock_offset_s``, s.
    clock_offset_method : str
        ``cross-correlation``, ``forced`` or ``none``.
    clock_correlation : float or None
        Correlation of the two currents at the chosen offset.
    current_range_a : (float, float) or None
        Reported current covered by the used plateaus, A.
    true_current_range_a : (float, float) or None
        Supply current covered by the used plateaus, A.
    curvature_p : float or None
        p-value of a quadratic term added to the fit.
    trusted_range_a : (float, float) or None
        Reported-current range over which a straight line fits within
        tolerance when the sensor is not linear.
    fit_method : str
        How the fit was made.
    reported_signal : str
        Which log signal was calibrated (``battery[0].current_a``...).
    psu_columns : str
        Which supply columns were used.
    warnings : tuple of str
        Everything doubtful, one sentence each.
    failed_checks : tuple of str
        The warnings that are failed checks of the fit itself (R² below
        0.995, fewer than 4 plateaus, curvature); ``calibrate`` writes such
        a record only with ``--accept-warnings``, and
        :func:`~rotequil_logs.calibration.calibration_warnings` repeats them
        wherever the record is applied.
    vehicle_ids : tuple of str
        Vehicle identities the bench log carried, as ``kind=value``
        (``sys_uuid=0006…``, ``sysid=1``, ``ros_namespace=quad1``; see
        :func:`~rotequil_logs.calibration.log_vehicle_ids`), so a flight log of
        another vehicle can be told apart by id and not only by name.
    sources : tuple of SourceFile
        The bench log and the supply CSV with their SHA-256.
    created_utc : str
        ISO-8601 creation time (UTC).
    tool_version : str
        ``rotequil_logs.__version__`` that wrote it.
    schema_version : int
        JSON layout version (:data:`SCHEMA_VERSION`).
    """

    vehicle: str
    slope: float
    offset_a: float
    slope_ci95: Range | None = None
    offset_ci95_a: Range | None = None
    r2: float | None = None
    covariance: tuple[float, float, float] | None = None
    dof: int = 0
    residual_std_a: float | None = None
    plateaus: tuple[PlateauRecord, ...] = ()
    idle_power_w: float = 0.0
    idle_power_std_w: float | None = None
    idle_power_ci95_w: Range | None = None
    idle_current_a: float | None = None
    idle_source: str = ""
    clock_offset_s: float = 0.0
    clock_offset_method: str = "none"
    clock_correlation: float | None = None
    current_range_a: Range | None = None
    true_current_range_a: Range | None = None
    curvature_p: float | None = None
    trusted_range_a: Range | None = None
    fit_method: str = ""
    reported_signal: str = ""
    psu_columns: str = ""
    warnings: tuple[str, ...] = ()
    failed_checks: tuple[str, ...] = ()
    vehicle_ids: tuple[str, ...] = ()
    sources: tuple[SourceFile, ...] = ()
    created_utc: str = ""
    tool_version: str = ""
    schema_version: int = SCHEMA_VERSION

    def __post_init__(self) -> None:
        for name in ("slope", "offset_a", "idle_power_w", "clock_offset_s"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise CalibrationError(
                    f"calibration {self.vehicle!r}: {name} must be a finite number, got {value!r}."
                )

    @property
    def n_plateaus(self) -> int:
        """Plateaus used in the fit."""
        return sum(p.used for p in self.plateaus)

    @property
    def residuals_a(self) -> tuple[float, ...]:
        """Residual of every plateau (used or not), A."""
        return tuple(p.residual_a for p in self.plateaus)

    @property
    def is_identity(self) -> bool:
        """True for the "no calibration" map (slope 1, offset 0, idle 0, no plateaus or range)."""
        return (
            self.slope == 1.0
            and self.offset_a == 0.0
            and self.idle_power_w == 0.0
            and not self.plateaus
            and self.current_range_a is None
        )

    def summary(self) -> dict[str, Any]:
        """The ``calibrate --json`` keys (DESIGN.md contract), without ``record``."""
        return {
            "vehicle": self.vehicle,
            "slope": self.slope,
            "offset_a": self.offset_a,
            "slope_ci95": list(self.slope_ci95) if self.slope_ci95 else None,
            "offset_ci95_a": list(self.offset_ci95_a) if self.offset_ci95_a else None,
            "r2": self.r2,
            "idle_power_w": self.idle_power_w,
            "clock_offset_s": self.clock_offset_s,
            "n_plateaus": self.n_plateaus,
            "warnings": list(self.warnings),
            "failed_checks": list(self.failed_checks),
            "vehicle_ids": list(self.vehicle_ids),
        }

    # ------------------------------------------------------------------ JSON

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (non-finite floats become ``None``)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "plateaus":
                out[f.name] = [_plateau_to_dict(p) for p in value]
            elif f.name == "sources":
                out[f.name] = [{"role": s.role, "path": s.path, "sha256": s.sha256} for s in value]
            elif isinstance(value, tuple):
                out[f.name] = [_clean(v) for v in value]
            else:
                out[f.name] = _clean(value)
        out["n_plateaus"] = self.n_plateaus
        out["residuals_a"] = [_clean(r) for r in self.residuals_a]
        # schema version first, for humans reading the file
        return {"schema_version": out.pop("schema_version"), **out}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "calibration record") -> Calibration:
        """Build from :meth:`to_dict` output.

        Raises
        ------
        CalibrationError
            Missing or ill-typed keys, or a schema newer than this package's.
        """
        if not isinstance(data, Mapping):
            raise CalibrationError(f"{source}: expected a JSON object, found {type(data).__name__}.")
        version = data.get("schema_version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise CalibrationError(
                f"{source}: no integer schema_version; it is not a rotequil-logs calibration."
            )
        if version > SCHEMA_VERSION:
            raise CalibrationError(
                f"{source}: schema_version {version} is newer than this rotequil-logs reads "
                f"({SCHEMA_VERSION}); upgrade rotequil-logs."
            )
        for key in ("vehicle", "slope", "offset_a"):
            if key not in data:
                raise CalibrationError(f"{source}: key {key!r} is missing; re-run rotequil-logs calibrate.")
        try:
            kwargs: dict[str, Any] = {
                "vehicle": str(data["vehicle"]),
                "slope": _num(data["slope"]),
                "offset_a": _num(data["offset_a"]),
                "slope_ci95": _range(data.get("slope_ci95")),
                "offset_ci95_a": _range(data.get("offset_ci95_a")),
                "r2": _opt(data.get("r2")),
                "covariance": _triple(data.get("covariance")),
                "dof": int(data.get("dof", 0)),
                "residual_std_a": _opt(data.get("residual_std_a")),
                "plateaus": tuple(_plateau_from_dict(p) for p in data.get("plateaus", [])),
                "idle_power_w": _num(data.get("idle_power_w", 0.0)),
                "idle_power_std_w": _opt(data.get("idle_power_std_w")),
                "idle_power_ci95_w": _range(data.get("idle_power_ci95_w")),
                "idle_current_a": _opt(data.get("idle_current_a")),
                "idle_source": str(data.get("idle_source", "")),
                "clock_offset_s": _num(data.get("clock_offset_s", 0.0)),
                "clock_offset_method": str(data.get("clock_offset_method", "none")),
                "clock_correlation": _opt(data.get("clock_correlation")),
                "current_range_a": _range(data.get("current_range_a")),
                "true_current_range_a": _range(data.get("true_current_range_a")),
                "curvature_p": _opt(data.get("curvature_p")),
                "trusted_range_a": _range(data.get("trusted_range_a")),
                "fit_method": str(data.get("fit_method", "")),
                "reported_signal": str(data.get("reported_signal", "")),
                "psu_columns": str(data.get("psu_columns", "")),
                "warnings": tuple(str(w) for w in data.get("warnings", [])),
                "failed_checks": tuple(str(w) for w in data.get("failed_checks", [])),
                "vehicle_ids": tuple(str(v) for v in data.get("vehicle_ids", [])),
                "sources": tuple(
                    SourceFile(role=str(s["role"]), path=str(s["path"]), sha256=str(s["sha256"]))
                    for s in data.get("sources", [])
                ),
                "created_utc": str(data.get("created_utc", "")),
                "tool_version": str(data.get("tool_version", "")),
                "schema_version": version,
            }
        except (TypeError, ValueError, KeyError) as err:
            raise CalibrationError(
                f"{source}: malformed field ({err}); re-run rotequil-logs calibrate."
            ) from err
        return cls(**kwargs)

    def save(self, path: str | PathLike[str]) -> Path:
        """Write the record as JSON, atomically (temporary file, then rename).

        Parameters
        ----------
        path : path-like
            Destination; parent directories are created.

        Returns
        -------
        pathlib.Path
            The written file.
        """
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False, ensure_ascii=False) + "\n"
        return write_text_atomic(path, text)

    @classmethod
    def load(cls, path: str | PathLike[str]) -> Calibration:
        """Read a record written by :meth:`save`.

        Raises
        ------
        InputFileError
            The file is missing or unreadable.
        CalibrationError
            It is not valid JSON or not a calibration record of a known schema.
        """
        p = Path(path)
        check_regular_file(p, "calibration record")
        try:
            if p.stat().st_size > MAX_RECORD_BYTES:
                raise InputFileError(
                    f"{p}: is {p.stat().st_size:,} bytes; a calibration record is a few kilobytes, so this "
                    "is not one: re-run rotequil-logs calibrate."
                )
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise InputFileError(
                f"{p}: no such calibration record; run rotequil-logs calibrate first."
            ) from None
        except (OSError, UnicodeDecodeError) as err:
            raise InputFileError(f"{p}: cannot be read as a calibration record ({err}).") from err
        try:
            data = json.loads(text)
        except RecursionError as err:
            raise CalibrationError(
                f"{p}: not a calibration record (its JSON is nested too deeply to read); "
                "re-run rotequil-logs calibrate."
            ) from err
        except json.JSONDecodeError as err:
            raise CalibrationError(
                f"{p}: not valid JSON (line {err.lineno}, column {err.colno}: {err.msg}); "
                "re-run rotequil-logs calibrate."
            ) from err
        return cls.from_dict(data, source=str(p))


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _num(value: Any) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"expected a number, found {value!r}")
    return float(value)


def _opt(value: Any) -> float | None:
    return None if value is None else _num(value)


def _range(value: Any) -> Range | None:
    if value is None:
        return None
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise TypeError(f"expected [low, high], found {value!r}")
    return (_num(value[0]), _num(value[1]))


def _triple(value: Any) -> tuple[float, float, float] | None:
    if value is None:
        return None
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 3:
        raise TypeError(f"expected three numbers, found {value!r}")
    return (_num(value[0]), _num(value[1]), _num(value[2]))


def _plateau_to_dict(p: PlateauRecord) -> dict[str, Any]:
    out = {f.name: _clean(getattr(p, f.name)) for f in fields(p)}
    out["duration_s"] = _clean(p.duration_s)
    return out


def _plateau_from_dict(d: Mapping[str, Any]) -> PlateauRecord:
    if not isinstance(d, Mapping):
        raise TypeError(f"expected a plateau object, found {d!r}")
    return PlateauRecord(
        start_s=_num(d["start_s"]),
        end_s=_num(d["end_s"]),
        reported_a=_num(d["reported_a"]),
        true_a=_num(d["true_a"]),
        reported_std_a=_num(d.get("reported_std_a", 0.0)),
        true_std_a=_num(d.get("true_std_a", 0.0)),
        n_reported=int(d.get("n_reported", 0)),
        n_true=int(d.get("n_true", 0)),
        voltage_v=_num(d.get("voltage_v", 0.0)),
        power_w=_num(d.get("power_w", 0.0)),
        residual_a=_num(d.get("residual_a", 0.0)),
        used=bool(d.get("used", True)),
        idle=bool(d.get("idle", False)),
    )
