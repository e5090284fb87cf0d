"""One error hierarchy for the whole package.

Every error a user can cause derives from :class:`RotequilError` and from the
builtin it most resembles, so callers can catch either. The CLI is the one
place these become exit codes (2 for a user error); a message is written as
one or two plain sentences: what failed, where, why, and what to do next.
"""

from __future__ import annotations

__all__ = [
    "AlignmentError",
    "CalibrationError",
    "ConfigError",
    "CorruptLogError",
    "InputFileError",
    "MissingSignalError",
    "ModelDomainError",
    "RotequilError",
    "StoreError",
    "UnknownFormatError",
]


class RotequilError(Exception):
    """Base of every error rotequil-logs raises on purpose."""


class InputFileError(RotequilError, ValueError):
    """A file the user named is missing, empty or cannot be read."""


class UnknownFormatError(InputFileError):
    """No reader recognises the file (by magic bytes or suffix)."""


class CorruptLogError(InputFileError):
    """A log is damaged beyond what the reader can recover."""


class MissingSignalError(RotequilError, LookupError):
    """A canonical signal the caller needs is not in the log."""


class CalibrationError(RotequilError, ValueError):
    """A calibration cannot be fitted, loaded or applied."""


class ModelDomainError(RotequilError, ValueError):
    """Physical-model inputs outside their domain (e.g. beta >= 90 deg)."""


class ConfigError(RotequilError, ValueError):
    """A pipeline, parameter or mapping file is invalid."""


class StoreError(RotequilError, OSError):
    """The result store cannot be read or written."""


class AlignmentError(RotequilError, ValueError):
    """Two sources' clocks cannot be put on one timeline without help (pass ``--offset``)."""
