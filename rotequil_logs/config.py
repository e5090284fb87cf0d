"""Validated configuration: ``[system]`` parameters, ``--params`` files, pipelines and mappings.

Every configuration file is a pydantic v2 model with ``extra="forbid"`` (an
unknown key is an error, with a "did you mean"), and every way a file can be
wrong -- missing, unreadable, not UTF-8, not TOML, a key of the wrong type or
out of range, a path that does not exist -- becomes one
:class:`~rotequil_logs.errors.ConfigError` whose message is one sentence: the
file, the key path written as ``flights[2].logs.quad1`` (arrays count from 0),
what was found and what is expected.

Files
-----
``--params FILE.toml`` (:class:`ParamsFile`, :func:`load_params`)
    ``[system]`` (:class:`SystemConfig`) plus, optionally, ``[segmentation]``
    and ``[window]`` (:mod:`rotequil_logs.options`).
Pipeline TOML (:class:`PipelineConfig`, :func:`load_pipeline`)
    DESIGN.md's campaign definition: ``[campaign]``, ``[system]``,
    ``[[vehicles]]``, ``[[flights]]`` with ``[flights.logs]``, ``[window]``,
    ``[segmentation]``, ``[report]``. Paths are relative to the TOML file.
Mapping TOML (:class:`MappingDoc`, :func:`validate_mapping`)
    The topic/field -> canonical stream rules of :mod:`rotequil_logs.ingest.mapping`.

Examples
--------
>>> SystemConfig(payload_mass_kg=1.2).to_params().payload_mass_kg
1.2
>>> try:
...     parse_config(ParamsFile, {"system": {"quad_mass": 1.0}}, source="p.toml")
... except ConfigError as err:
...     print(err)
p.toml: unknown key system.quad_mass (did you mean 'quad_mass_kg'?); valid keys: quad_mass_kg, payload_mass_kg, tether_length_m, rotor_radius_m, rotors, air_density_kg_m3, g_m_s2.
"""

from __future__ import annotations

import difflib
import re
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, TypeVar, Union, get_args, get_origin

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from .errors import ConfigError
from .model._domain import STANDARD_GRAVITY_M_S2
from .model.params import SystemParams
from .options import SegmentationOptions, WindowOptions
from .streams import CANONICAL_COLUMNS
from .vocab import FORMAT_NAMES, FlightMode, StreamOrigin

__all__ = [
    "SHARED_LOGS",
    "ColumnSpec",
    "DeriveSpec",
    "FlightConfig",
    "MappingDoc",
    "ParamsFile",
    "PipelineConfig",
    "ReportConfig",
    "StreamRule",
    "SystemConfig",
    "VehicleConfig",
    "config_error",
    "key_path",
    "load_params",
    "load_pipeline",
    "parse_config",
    "read_toml",
    "validate_mapping",
]

M = TypeVar("M", bound=BaseModel)

#: Key of ``[flights.logs]`` for sources every vehicle of the flight sees (motion capture).
SHARED_LOGS = "shared"

#: How alike (difflib ratio) a key must be to a valid one to be offered as "did you mean".
_CUTOFF = 0.75

#: A TOML number (an integer is accepted, a string or a boolean is not), finite.
Number = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
Name = Annotated[str, Field(strict=True, min_length=1)]


class _Config(BaseModel):
    # defer_build: a model's validator is built when it first validates, so an ingest does not pay
    # for the pipeline and params models it never uses (about 40 ms of its start-up, issue 12)
    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)


# ============================================================================ the converter


def key_path(loc: Sequence[int | str]) -> str:
    """A pydantic error location as a key path: ``("flights", 2, "logs", "quad1")`` -> ``flights[2].logs.quad1``.

    Examples
    --------
    >>> key_path(("flights", 2, "logs", "quad1", 0))
    'flights[2].logs.quad1[0]'
    >>> key_path(())
    '(top level)'
    """
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            text = part if re.fullmatch(r"[A-Za-z0-9_-]+", part) else f'"{part}"'
            out += f".{text}" if out else text
    return out or "(top level)"


def _found(value: Any) -> str:
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, list | tuple):
        return "an array"
    if isinstance(value, bool):
        return "true" if value else "false"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model an annotation holds (through Annotated, Optional, list, dict)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    origin = get_origin(annotation)
    if origin is Annotated:
        return _model_in(get_args(annotation)[0])
    if origin in (Union, types.UnionType):
        for arg in get_args(annotation):
            found = _model_in(arg)
            if found is not None:
                return found
    return None


def _step(annotation: Any, part: int | str) -> Any:
    """The annotation one location step below ``annotation`` (None when unknown)."""
    origin = get_origin(annotation)
    if origin is Annotated:
        return _step(get_args(annotation)[0], part)
    if origin in (Union, types.UnionType):
        for arg in get_args(annotation):
            if arg is not type(None):
                return _step(arg, part)
        return None
    model = _model_in(annotation)
    if model is not None and isinstance(part, str):
        info = model.model_fields.get(part)
        if info is None:
            return None
        hints = typing.get_type_hints(model, include_extras=True)
        return hints.get(part, info.annotation)
    if origin in (list, tuple, Sequence) and isinstance(part, int):
        args = get_args(annotation)
        return args[0] if args else None
    if origin in (dict, Mapping) and isinstance(part, str):
        args = get_args(annotation)
        return args[1] if len(args) == 2 else None
    return None


def _valid_keys(root: type[BaseModel], loc: Sequence[int | str]) -> list[str]:
    """Field names of the model that holds the last key of ``loc`` (empty when not a model)."""
    annotation: Any = root
    for part in loc[:-1]:
        annotation = _step(annotation, part)
        if annotation is None:
            return []
    model = _model_in(annotation)
    if model is None:
        return []
    hidden: frozenset[str] = getattr(model, "HIDDEN_KEYS", frozenset())
    return [k for k in model.model_fields if k not in hidden]


def _expected(err: Mapping[str, Any]) -> str:
    kind = err["type"]
    if kind in ("model_type", "model_attributes_type", "dict_type", "mapping_type"):
        return "a table"
    if kind in ("list_type", "tuple_type", "sequence_str"):
        return "an array"
    if kind == "too_short" and "min_length" in err.get("ctx", {}):
        return f"at least {err['ctx']['min_length']} entries"
    if kind in ("string_too_short",):
        return "a non-empty string"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return "a whole number"
    if kind in ("float_type", "float_parsing"):
        return "a number"
    if kind in ("string_type",):
        return "a string"
    if kind in ("path_type",):
        return "a path (a string)"
    if kind in ("bool_type", "bool_parsing"):
        return "true or false"
    msg = str(err["msg"])
    for prefix in ("Input should be ", "Value error, ", "Assertion failed, "):
        if msg.startswith(prefix):
            msg = msg[len(prefix) :]
    return msg.rstrip(".")


def _one_error(root: type[BaseModel], err: Mapping[str, Any]) -> str:
    loc = tuple(err["loc"])
    where = key_path(loc)
    kind = err["type"]
    if kind == "extra_forbidden":
        valid = _valid_keys(root, loc)
        key = str(loc[-1]) if loc else ""
        guess = difflib.get_close_matches(key, valid, n=1, cutoff=_CUTOFF)
        hint = f" (did you mean {guess[0]!r}?)" if guess else ""
        listed = f"; valid keys: {', '.join(valid)}" if valid else "; remove it"
        return f"unknown key {where}{hint}{listed}"
    if kind == "missing":
        parent: Any = root
        for part in loc:
            parent = _step(parent, part) if parent is not None else None
        if _model_in(parent) is not None:
            return f"no [{where}] table; add one"
        if get_origin(parent) is list and _model_in(get_args(parent)[0]) is not None:
            return f"no [[{where}]] entries; add at least one"
        return f"{where} is missing; add it"
    if kind == "value_error" and isinstance(err.get("input"), Mapping):
        return f"{where}: {_expected(err)}" if loc else _expected(err)
    return f"{where} is {_found(err.get('input'))}; expected {_expected(err)}"


def config_error(source: str | Path, root: type[BaseModel], err: ValidationError) -> ConfigError:
    """One :class:`ConfigError` sentence for a pydantic :class:`ValidationError`.

    Parameters
    ----------
    source : str or Path
        The file (or a description of where the document came from).
    root : type of BaseModel
        The model the document was validated against (for "did you mean").
    err : pydantic.ValidationError
        The error; the first problem is described, the count of the others added.
    """
    errors = err.errors(include_url=False)
    first = _one_error(root, errors[0]) if errors else str(err)
    more = f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
    return ConfigError(f"{source}: {first}{more}.")


def read_toml(path: str | Path, *, what: str = "config file") -> dict[str, Any]:
    """Read a TOML file, every failure a :class:`ConfigError` naming the file.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file is, for messages (``params file``, ``pipeline``, ``mapping``).

    Raises
    ------
    ConfigError
        The file is missing, a directory, unreadable, not UTF-8 text or not valid TOML.
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{what} {p} does not exist; check the path.")
    if p.is_dir():
        raise ConfigError(f"{what} {p} is a directory; give a TOML file.")
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{what} {p} is not a text file (byte {err.start} is not UTF-8); give a TOML file."
        ) from err
    except OSError as err:
        raise ConfigError(f"cannot read {what} {p}: {err.strerror or err}.") from err
    return parse_toml(text, source=f"{what} {p}")


def parse_toml(text: str, *, source: str) -> dict[str, Any]:
    """Parse TOML text; a syntax error is a :class:`ConfigError` naming ``source`` and the line."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{source} is not valid TOML: {err}; fix the syntax there.") from err


def parse_config(
    model: type[M],
    doc: Mapping[str, Any],
    *,
    source: str | Path,
    context: Mapping[str, Any] | None = None,
) -> M:
    """Validate a loaded document against ``model``; a bad one is one :class:`ConfigError`.

    Raises
    ------
    ConfigError
        Naming ``source``, the key path, what was found and what is expected.
    """
    try:
        return model.model_validate(doc, context=dict(context or {}))
    except ValidationError as err:
        raise config_error(source, model, err) from None


# ============================================================================ [system], --params


class SystemConfig(_Config):
    """The ``[system]`` table: physical parameters (defaults: the paper's vehicle).

    Attributes
    ----------
    quad_mass_kg, payload_mass_kg : float
        Mass of one quadrotor m_q and of the shared payload m_p, kg.
    tether_length_m : float
        Tether length ℓ, m.
    rotor_radius_m : float
        Propeller radius r_p, m.
    rotors : int
        Rotors per vehicle N_p.
    air_density_kg_m3 : float
        Air density ρ, kg/m³.
    g_m_s2 : float
        Gravitational acceleration, m/s².
    """

    quad_mass_kg: Positive = 0.7
    payload_mass_kg: Positive = 0.6
    tether_length_m: Positive = 1.0
    rotor_radius_m: Positive = 0.1
    rotors: Annotated[int, Field(strict=True, ge=1, le=64)] = 4
    air_density_kg_m3: Positive = 1.225
    g_m_s2: Positive = STANDARD_GRAVITY_M_S2

    def to_params(self) -> SystemParams:
        """The :class:`~rotequil_logs.model.params.SystemParams` the model code uses."""
        return SystemParams(**self.model_dump())


class ParamsFile(_Config):
    """A ``--params FILE.toml``: ``[system]``, optionally ``[segmentation]`` and ``[window]``."""

    system: SystemConfig
    segmentation: SegmentationOptions = Field(default_factory=lambda: SegmentationOptions.model_validate({}))
    window: WindowOptions = Field(default_factory=lambda: WindowOptions.model_validate({}))

    @model_validator(mode="before")
    @classmethod
    def _system_keys_at_top(cls, data: Any) -> Any:
        if isinstance(data, Mapping) and "system" not in data:
            stray = [k for k in data if k in SystemConfig.model_fields]
            if stray:
                raise ValueError(
                    f"no [system] table ({', '.join(stray)} at the top level belongs under [system])"
                )
        return data

    @property
    def params(self) -> SystemParams:
        """The ``[system]`` table as :class:`SystemParams`."""
        return self.system.to_params()


def load_params(path: str | Path) -> ParamsFile:
    """Read and validate a ``--params FILE.toml``.

    Raises
    ------
    ConfigError
        The file is missing, unreadable or not TOML, has no ``[system]`` table, an
        unknown key or a value of the wrong type or out of range.
    """
    p = Path(path)
    return parse_config(ParamsFile, read_toml(p, what="params file"), source=p)


# ============================================================================ pipelines


def _resolve(value: Any, info: ValidationInfo) -> Any:
    base = (info.context or {}).get("base_dir")
    if isinstance(value, str) and value and base is not None:
        return (Path(base) / value).resolve()
    return value


class CampaignTable(_Config):
    """``[campaign]``: the campaign's name."""

    name: Name


class VehicleConfig(_Config):
    """One ``[[vehicles]]`` entry: the vehicle's name and its calibration record."""

    name: Name
    calibration: Path | None = None

    @field_validator("calibration", mode="before")
    @classmethod
    def _path(cls, value: Any, info: ValidationInfo) -> Any:
        if not isinstance(value, str | Path | None) or value == "":
            raise ValueError("a path to a calibration record (JSON)")
        return _resolve(value, info)


def _tag_value(value: Any) -> Any:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    return value


class FlightConfig(_Config):
    """One ``[[flights]]`` entry.

    Attributes
    ----------
    name : str
        Flight name (unique in the pipeline).
    mode : {"static", "rotating"}
        Formation mode.
    beta_deg : float or None
        Reference tether angle from vertical, deg (used where the logs cannot measure it).
    logs : dict of str to list of Path
        ``[flights.logs]``: vehicle name -> its logs, plus ``shared`` (sources every
        vehicle sees, e.g. motion capture).
    tags : dict of str to str
        Free labels stored with the flight (pilot, battery...).
    offsets : dict of str to float
        Source file name -> clock offset (s) forced onto the flight's timeline.
    """

    name: Name
    mode: FlightMode
    beta_deg: Annotated[float | None, Field(strict=True, allow_inf_nan=False, ge=0, lt=90)] = None
    logs: dict[str, list[Path]]
    tags: dict[str, Annotated[str, BeforeValidator(_tag_value), Field(strict=True)]] = {}
    offsets: dict[str, Number] = {}

    @field_validator("logs", mode="before")
    @classmethod
    def _paths(cls, value: Any, info: ValidationInfo) -> Any:
        if not isinstance(value, Mapping):
            return value
        out: dict[str, Any] = {}
        for key, paths in value.items():
            if isinstance(paths, str):  # one file: accept it without the brackets
                paths = [paths]
            if isinstance(paths, list) and all(isinstance(p, str) and p for p in paths):
                out[key] = [_resolve(p, info) for p in paths]
            else:
                out[key] = paths  # pydantic names what is wrong
        return out

    @property
    def vehicles(self) -> list[str]:
        """The vehicles with logs in this flight (every key of ``logs`` but ``shared``)."""
        return [k for k in self.logs if k != SHARED_LOGS]

    def sources(self, vehicle: str) -> list[Path]:
        """What ``vehicle`` sees in this flight: its own logs, then the shared ones."""
        return [*self.logs.get(vehicle, []), *self.logs.get(SHARED_LOGS, [])]


class ReportConfig(_Config):
    """``[report]``: where the campaign report is written."""

    out: Path | None = None

    @field_validator("out", mode="before")
    @classmethod
    def _path(cls, value: Any, info: ValidationInfo) -> Any:
        if not isinstance(value, str | Path | None) or value == "":
            raise ValueError("a path to an HTML file")
        return _resolve(value, info)


class PipelineConfig(_Config):
    """A pipeline TOML (DESIGN.md): a campaign's vehicles, flights, windows and report.

    Paths are resolved relative to the TOML file by :func:`load_pipeline`
    (validation context ``base_dir``); without one they stay as written.
    """

    campaign: CampaignTable
    system: SystemConfig = SystemConfig()
    vehicles: list[VehicleConfig] = Field(min_length=1)
    flights: list[FlightConfig] = Field(min_length=1)
    window: WindowOptions = Field(default_factory=lambda: WindowOptions.model_validate({}))
    segmentation: SegmentationOptions = Field(default_factory=lambda: SegmentationOptions.model_validate({}))
    report: ReportConfig = ReportConfig()

    @property
    def params(self) -> SystemParams:
        """The ``[system]`` table as :class:`SystemParams`."""
        return self.system.to_params()

    def vehicle(self, name: str) -> VehicleConfig:
        """The ``[[vehicles]]`` entry called ``name``.

        Raises
        ------
        ConfigError
            No vehicle of that name.
        """
        for v in self.vehicles:
            if v.name == name:
                return v
        raise ConfigError(
            f"the pipeline has no vehicle {name!r}; its vehicles: {', '.join(v.name for v in self.vehicles)}."
        )


def _unique(names: list[str], what: str, source: Path) -> None:
    seen: set[str] = set()
    for i, n in enumerate(names):
        if n in seen:
            raise ConfigError(f"{source}: {what}[{i}].name is {n!r} again; give each entry its own name.")
        seen.add(n)


def _check_pipeline(cfg: PipelineConfig, source: Path, *, check_files: bool) -> None:
    _unique([v.name for v in cfg.vehicles], "vehicles", source)
    _unique([f.name for f in cfg.flights], "flights", source)
    names = [v.name for v in cfg.vehicles]
    if check_files:
        for i, v in enumerate(cfg.vehicles):
            if v.calibration is not None and not v.calibration.is_file():
                raise ConfigError(
                    f"{source}: vehicles[{i}].calibration: {v.calibration} does not exist; "
                    f"fit it with rotequil-logs calibrate ... --vehicle {v.name} --out {v.calibration}."
                )
    for i, f in enumerate(cfg.flights):
        if not f.vehicles:
            raise ConfigError(
                f"{source}: flights[{i}].logs has no vehicle's logs (only {SHARED_LOGS!r}); "
                f"add logs for one of {', '.join(names)}."
            )
        files: set[str] = set()
        for key, paths in f.logs.items():
            where = key_path(("flights", i, "logs", key))
            if key != SHARED_LOGS and key not in names:
                guess = difflib.get_close_matches(key, [*names, SHARED_LOGS], n=1, cutoff=_CUTOFF)
                hint = f"did you mean {guess[0]!r}? " if guess else ""
                raise ConfigError(
                    f"{source}: {where} names no vehicle of [[vehicles]]; {hint}"
                    f"expected one of {', '.join([*names, SHARED_LOGS])}."
                )
            if not paths:
                raise ConfigError(f"{source}: {where} is an empty array; expected at least one log path.")
            for j, p in enumerate(paths):
                files.add(p.name)
                if check_files and not p.exists():
                    raise ConfigError(f"{source}: {where}[{j}]: {p} does not exist; check the path.")
        for name in f.offsets:
            if name not in files:
                raise ConfigError(
                    f"{source}: {key_path(('flights', i, 'offsets', name))} names no log of this flight; "
                    f"expected one of {', '.join(sorted(files))}."
                )


def load_pipeline(path: str | Path, *, check_files: bool = True) -> PipelineConfig:
    """Read and validate a pipeline TOML; its paths become paths relative to the file's directory.

    Parameters
    ----------
    path : str or Path
        The pipeline TOML.
    check_files : bool
        Also require every log and calibration file to exist (default).

    Raises
    ------
    ConfigError
        The file cannot be read or is not TOML; a key is unknown, missing, of the wrong
        type or out of range; two vehicles or flights share a name; a flight's logs name
        a vehicle that ``[[vehicles]]`` does not have; an offset names no log of its
        flight; a log or calibration file does not exist. The message names the key
        (``flights[2].logs.quad1``).
    """
    p = Path(path)
    doc = read_toml(p, what="pipeline")
    cfg = parse_config(PipelineConfig, doc, source=p, context={"base_dir": p.parent})
    _check_pipeline(cfg, p, check_files=check_files)
    return cfg


# ============================================================================ mapping TOML

#: Quaternion conversions a mapping may name (the engine's table).
QuatConversion = Literal["ned_frd_to_enu_flu", "none"]
DeriveOp = Literal["quaternion_from_euler", "select_rows", "bitmask", "sum_valid", "local_from_geodetic"]


def _regex(value: Any) -> Any:
    if isinstance(value, str):
        try:
            re.compile(value)
        except re.error as err:
            raise ValueError(f"a regular expression ({err})") from None
    return value


Regex = Annotated[str, Field(strict=True, min_length=1), BeforeValidator(_regex)]


def _column_spec(value: Any) -> Any:
    if isinstance(value, str):
        return {"field": value}
    if not isinstance(value, Mapping):
        raise ValueError('a field name ("field" or "-field") or a table with a \'field\' key')
    return value


class ColumnSpec(_Config):
    """How one canonical column is computed from a source field.

    ``"field"`` / ``"-field"`` is short for ``{field = "field"}`` /
    ``{field = "field", scale = -1}``.

    Attributes
    ----------
    field : str
        Source field name (flattened: ``q[0]``, ``esc[1].esc_current``); a leading
        ``-`` negates.
    scale, offset : float
        ``value * scale + offset``.
    missing : list of float
        Raw values meaning "not measured" (become NaN).
    valid_min, valid_max : float or None
        Raw values outside become NaN.
    equals : float or None
        The column is 1.0 where the raw value equals this, else 0.0.
    """

    field: Annotated[str, Field(strict=True)]  # "" only under [stream.each_index]: the prefix alone
    scale: Number = 1.0
    offset: Number = 0.0
    missing: list[Number] = []
    valid_min: Number | None = None
    valid_max: Number | None = None
    equals: Number | None = None


class QuaternionSpec(_Config):
    """``[stream.quaternion]``: qw, qx, qy, qz from four fields, scalar first, with a frame conversion."""

    fields: Annotated[list[Name], Field(min_length=4, max_length=4)]
    convert: QuatConversion = "none"


class EulerSpec(_Config):
    """``[stream.euler]``: the attitude from roll, pitch, yaw fields (rad, ZYX; ``-field`` negates)."""

    fields: Annotated[list[Name], Field(min_length=3, max_length=3)]
    convert: QuatConversion = "none"


class EachIndexSpec(_Config):
    """``[stream.each_index]``: one stream per array element (``esc[{i}].``), up to ``max``."""

    prefix: Name
    count_field: Name | None = None
    max: Annotated[int, Field(strict=True, ge=1, le=64)] = 8
    start: Annotated[int, Field(strict=True, ge=0, le=64)] = 0

    @field_validator("prefix")
    @classmethod
    def _has_index(cls, value: str) -> str:
        if "{i}" not in value:
            raise ValueError("a prefix with '{i}' where the element number goes (e.g. \"esc[{i}].\")")
        return value


class StreamRule(_Config):
    """One ``[[stream]]`` entry: which topic becomes which canonical stream, and how.

    Attributes
    ----------
    kind : str
        Canonical stream kind (a key of :data:`~rotequil_logs.streams.CANONICAL_COLUMNS`).
    topic, topic_pattern, type : str or None
        What the rule matches: a topic name, a regex over topic names (its group
        ``instance`` names the stream), a message type. At least one.
    instances : {"each", "first"} or None
        One stream per topic instance, or the first only (default by kind).
    columns : dict of str to ColumnSpec
        Canonical column (of the kind) -> how it is computed.
    quaternion : QuaternionSpec or None
        Attitude quaternion from four fields.
    each_index : EachIndexSpec or None
        One stream per array element (per-ESC arrays); ``start`` is the first element's number.
    euler : EulerSpec or None
        Attitude from roll, pitch and yaw fields instead of a quaternion.
    instance : str or None
        A fixed instance label for the stream (``pose[payload]``).
    labels : dict of str to dict of int to str
        Names of integer codes of a column (flight-mode numbers).
    origin : {"onboard", "external"} or None
        Who produced the values (:attr:`rotequil_logs.streams.Provenance.origin`):
        the vehicle's own estimator, or a system outside it (motion capture).
    """

    kind: Name
    topic: Name | None = None
    topic_pattern: Regex | None = None
    type: Name | None = None
    instances: Literal["each", "first"] | None = None
    columns: dict[str, Annotated[ColumnSpec, BeforeValidator(_column_spec)]] = {}
    quaternion: QuaternionSpec | None = None
    each_index: EachIndexSpec | None = None
    labels: dict[str, dict[int, Annotated[str, Field(strict=True)]]] = {}
    euler: EulerSpec | None = None
    instance: Name | None = None
    origin: StreamOrigin | None = None

    @field_validator("kind")
    @classmethod
    def _kind(cls, value: str) -> str:
        if value not in CANONICAL_COLUMNS:
            guess = difflib.get_close_matches(value, list(CANONICAL_COLUMNS), n=1, cutoff=_CUTOFF)
            hint = f" (did you mean {guess[0]!r}?)" if guess else ""
            raise ValueError(f"a canonical stream kind{hint}: one of {', '.join(CANONICAL_COLUMNS)}")
        return value

    @field_validator("columns", "labels")
    @classmethod
    def _columns_of_kind(cls, value: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
        kind = info.data.get("kind")
        if kind is None:  # the kind itself is wrong: that error is reported
            return value
        known = CANONICAL_COLUMNS[kind]
        for name in value:
            if name not in known:
                guess = difflib.get_close_matches(name, list(known), n=1, cutoff=_CUTOFF)
                hint = f"did you mean {guess[0]!r}? " if guess else ""
                raise ValueError(
                    f"{name!r} is not a {kind} column ({hint}the {kind} columns: {', '.join(known)})"
                )
        return value

    @model_validator(mode="after")
    def _consistent(self) -> StreamRule:
        if self.topic is None and self.topic_pattern is None and self.type is None:
            raise ValueError("the rule needs topic, topic_pattern or type (what it matches)")
        if not self.columns and self.quaternion is None and self.euler is None:
            raise ValueError(
                "the rule needs [stream.columns], [stream.quaternion] or [stream.euler] (what it builds)"
            )
        if self.quaternion is not None and self.euler is not None:
            raise ValueError("give [stream.quaternion] or [stream.euler], not both")
        empty = [name for name, spec in self.columns.items() if spec.field.lstrip("-") == ""]
        if empty and self.each_index is None:
            raise ValueError(
                f"column {empty[0]!r} has an empty field; only a rule with [stream.each_index] may use "
                "the prefix alone as the field"
            )
        return self


class SumTerm(_Config):
    """One term of a ``sum_valid`` derivation: fields matching ``pattern``, skipping ``invalid`` values."""

    pattern: Regex
    invalid: list[Number] = []


class DeriveSpec(_Config):
    """One ``[[derive]]`` entry: a field computed by the adapter before the mapping.

    ``op`` decides which other keys it needs (see
    :func:`rotequil_logs.ingest.dataflash.derive_tables`).
    """

    op: DeriveOp
    topic: Name
    fields: list[Name] | None = None
    field: Name | None = None
    unit: Literal["deg", "rad"] | None = None
    into: Name | list[Name]
    in_: list[Number] | None = Field(None, alias="in")
    mask: Annotated[int, Field(strict=True, ge=1)] | None = None
    terms: list[SumTerm] | None = None

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, defer_build=True)

    @model_validator(mode="after")
    def _needs(self) -> DeriveSpec:
        need: dict[str, tuple[str, ...]] = {
            "quaternion_from_euler": ("fields",),
            "select_rows": ("field", "in_"),
            "bitmask": ("field", "mask"),
            "sum_valid": ("terms",),
            "local_from_geodetic": ("fields",),
        }
        missing = [k.rstrip("_") for k in need[self.op] if getattr(self, k) is None]
        if missing:
            raise ValueError(f"op {self.op} needs {' and '.join(missing)}")
        count = {"quaternion_from_euler": 3, "local_from_geodetic": 2}.get(self.op)
        if count is not None and self.fields is not None and len(self.fields) != count:
            raise ValueError(f"op {self.op} needs {count} fields, not {len(self.fields)}")
        return self


def _vehicle_group(value: str) -> str:
    if "vehicle" not in re.compile(value).groupindex:
        raise ValueError("a regular expression with a group (?P<vehicle>...) naming the vehicle")
    return value


class BodiesTable(_Config):
    """``[bodies]`` of the ROS mapping: the payload's body name and the topic -> vehicle patterns."""

    payload: Name = "payload"
    vehicle_patterns: list[Annotated[Regex, AfterValidator(_vehicle_group)]] = []


class DataflashTable(_Config):
    """``[dataflash]``: instance columns, legacy numbered messages, legacy integer scales."""

    instance_fields: dict[str, list[Name]] = {}
    numbered_instances: list[Name] = []
    legacy_integer_scale: dict[str, Number] = {}


class SplitArrays(_Config):
    """One ``[[tlog.split_arrays]]`` entry: per-ESC arrays split into one table per ESC."""

    topic_pattern: Regex
    fields: list[Name] = Field(min_length=1)
    first_offset: Annotated[int, Field(strict=True)] = 0
    first_field: Name | None = None


class TlogTable(_Config):
    """``[tlog]``: adapter settings of the MAVLink telemetry reader."""

    split_arrays: list[SplitArrays] = []


class MappingDoc(_Config):
    """A mapping TOML (packaged ``ingest/mappings/*.toml`` or a user's ``--mapping``).

    Besides ``[[stream]]`` rules and ``[[derive]]`` entries, a table named after a
    format (``[dataflash]``, ``[tlog]``, ``[crazyflie]``...) holds that adapter's own
    settings; ``[dataflash]`` and ``[tlog]`` are checked here, the others by their adapter.
    """

    stream: list[StreamRule] = []
    derive: list[DeriveSpec] = []
    bodies: BodiesTable | None = None
    dataflash: DataflashTable | None = None
    tlog: TlogTable | None = None
    adapters: dict[str, dict[str, Any]] = {}

    #: Not written in a file (filled from tables named after formats), so not offered as a key.
    HIDDEN_KEYS: ClassVar[frozenset[str]] = frozenset({"adapters"})

    @model_validator(mode="before")
    @classmethod
    def _adapter_tables(cls, data: Any) -> Any:
        if not isinstance(data, Mapping):
            return data
        out = dict(data)
        if "adapters" in out:
            raise ValueError("no key 'adapters' (a format's own settings go in a table named after it)")
        declared = set(cls.model_fields)
        extra = {k: out.pop(k) for k in list(out) if k in FORMAT_NAMES and k not in declared}
        if extra:
            out["adapters"] = extra
        return out


def validate_mapping(doc: Mapping[str, Any], *, source: str | Path) -> MappingDoc:
    """Validate a loaded mapping document.

    Raises
    ------
    ConfigError
        Naming ``source`` and the key (``stream[3].columns.current_a``): an unknown key
        or stream kind, a column that is neither a field name nor a table, a quaternion
        that is not a table of four fields, a bad regex, a prefix without ``{i}``...
    """
    return parse_config(MappingDoc, doc, source=source)
