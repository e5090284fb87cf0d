"""Value objects the analysis stages produce and the store, CLI and report consume.

Times are seconds on the flight's timeline: ``t_s`` of the flight's primary
(vehicle) log, i.e. seconds since that log's first sample. All objects are
frozen; ``to_dict()`` gives the JSON form ``ingest --json`` prints.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from .vocab import BetaSource, PhaseName, PowerSource

__all__ = ["Alignment", "Phase", "SourceInfo", "Window"]


@dataclass(frozen=True, slots=True)
class Phase:
    """One phase of a flight: ``[start_s, end_s)`` on the flight's timeline."""

    name: PhaseName
    start_s: float
    end_s: float

    @property
    def duration_s(self) -> float:
        """Length of the phase, s."""
        return self.end_s - self.start_s

    def to_dict(self) -> dict[str, Any]:
        """``{name, start_s, end_s}``."""
        return {"name": self.name, "start_s": self.start_s, "end_s": self.end_s}


@dataclass(frozen=True, slots=True)
class Alignment:
    """How one source's clock was put on the flight's timeline.

    ``flight t_s = source t_s + offset_s``. ``method`` is ``"primary"`` (the
    reference source itself), ``"utc"``, ``"xcorr:<signal>"`` or ``"forced"``;
    ``confidence`` is 0..1 (1 for primary/forced).
    """

    source: str
    offset_s: float
    method: str
    confidence: float
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        """``{source, offset_s, method, confidence, detail}``."""
        return dataclasses.asdict(self)


@dataclass(frozen=True, slots=True)
class SourceInfo:
    """One input file of a flight: path, format, SHA-256, clock offset."""

    path: str
    format: str
    sha256: str
    offset_s: float = 0.0
    role: str = "vehicle"  # "vehicle" (carries the vehicle's own data) or "pose" (motion capture)

    def to_dict(self) -> dict[str, Any]:
        """All fields as a dict."""
        return dataclasses.asdict(self)


@dataclass(frozen=True, slots=True)
class Window:
    """Statistics of one window of one flight (DESIGN.md's ``windows[]`` entry).

    Power is propulsion power (calibrated V·I minus idle power) when
    ``power_source == "electrical"``; actuator-disk power of the logged
    thrust when ``"thrust"``. ``power_ci95_w`` is ``(low, high)`` of the 95 %
    interval of the mean, computed with ``ci_method`` from ``n_eff``
    effectively independent samples. Values not measurable are ``None``.
    """

    phase: PhaseName
    start_s: float
    end_s: float
    power_source: PowerSource
    power_mean_w: float | None
    power_std_w: float | None
    power_min_w: float | None
    power_max_w: float | None
    power_ci95_w: tuple[float, float] | None
    n_eff: float | None
    ci_method: str
    electrical_power_mean_w: float | None
    voltage_mean_v: float | None
    current_mean_a: float | None
    energy_j: float | None
    covered_s: float
    omega_mean_rad_s: float | None
    beta_mean_deg: float | None
    beta_source: BetaSource
    tilt_mean_deg: float | None
    model_power_w: float | None
    measured_over_model: float | None
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (``power_ci95_w`` as a two-element list)."""
        d = dataclasses.asdict(self)
        d["power_ci95_w"] = list(self.power_ci95_w) if self.power_ci95_w is not None else None
        d["warnings"] = list(self.warnings)
        return d
