"""Options of the analysis stages: the ``[segmentation]`` and ``[window]`` tables.

Both are pydantic models (unknown keys are errors), used as they are by the
pipeline TOML and by ``--params`` files, and passed to the stages as frozen
values. Every default is documented here, since users set them in TOML.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .vocab import PhaseName

__all__ = ["SegmentationOptions", "WindowOptions"]


class SegmentationOptions(BaseModel):
    """Thresholds of the phase segmentation (``[segmentation]``).

    Attributes
    ----------
    airborne_height_m : float
        Height above the ground level (the median altitude while on the
        ground) above which a vehicle counts as airborne. Default 0.3 m.
    steady_vz_m_s : float
        A hover has a smoothed vertical speed below this. Default 0.15 m/s.
    rotating_omega_rad_s : float
        A formation rate above this counts as rotating. Default 0.3 rad/s.
    steady_omega_frac : float
        A rotating hover holds ω_C within this fraction of its plateau.
        Default 0.05.
    min_hover_s : float
        Shortest stretch that counts as a hover. Default 3 s.
    smooth_s : float
        Width of the smoothing applied to altitude, vertical speed and ω_C
        before thresholds are applied. Default 1 s.
    max_event_lag_s : float
        Events alone overstate airborne time: when the armed/landed state or
        the thrust says "flying" more than this long before the altitude
        lifts off (or after it touches down), the take-off start (landing
        end) moves to the altitude's own lift-off (touch-down). Default 5 s.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    airborne_height_m: float = Field(default=0.3, gt=0)
    steady_vz_m_s: float = Field(default=0.15, gt=0)
    rotating_omega_rad_s: float = Field(default=0.3, gt=0)
    steady_omega_frac: float = Field(default=0.05, gt=0, lt=1)
    min_hover_s: float = Field(default=3.0, gt=0)
    smooth_s: float = Field(default=1.0, gt=0)
    max_event_lag_s: float = Field(default=5.0, gt=0)


class WindowOptions(BaseModel):
    """Which part of a flight the statistics are reported for (``[window]``).

    The default is the paper's protocol: the last 20 s of each hover phase.

    Attributes
    ----------
    phase : str
        Phase whose instances get a window. Default ``"hover"``.
    last_s : float or None
        Window = the last ``last_s`` seconds of the phase (after ``skip_s``).
        Default 20 s. A phase shorter than that shrinks the window, with a
        warning.
    first_s : float or None
        Window = the first ``first_s`` seconds of the phase (after ``skip_s``)
        instead; excludes ``last_s``.
    skip_s : float
        Seconds dropped at the phase's start before the window is placed.
        Default 0.
    start_s, end_s : float or None
        An explicit window on the flight's timeline; replaces the phase rule.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    phase: PhaseName = "hover"
    last_s: float | None = Field(20.0, gt=0)
    first_s: float | None = Field(None, gt=0)
    skip_s: float = Field(0.0, ge=0)
    start_s: float | None = None
    end_s: float | None = None

    @model_validator(mode="after")
    def _one_rule(self) -> WindowOptions:
        if self.first_s is not None and "last_s" in self.model_fields_set:
            raise ValueError("give either first_s or last_s, not both")
        if (self.start_s is None) != (self.end_s is None):
            raise ValueError("an explicit window needs both start_s and end_s")
        if self.start_s is not None and self.end_s is not None and self.end_s <= self.start_s:
            raise ValueError("end_s must be after start_s")
        return self
