"""The system-parameter options every command shares: ``--params FILE.toml`` plus one flag per key.

A ``--params`` file is read with :func:`rotequil_logs.config.load_params`; a flag
given on the command line overrides the file's value, and a key neither sets keeps
the paper's default. Heavy modules (pydantic, numpy) are imported when used.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:  # pragma: no cover
    from ..config import ParamsFile
    from ..model.params import SystemParams

__all__ = [
    "AirDensityOpt",
    "ParamsOpt",
    "PayloadMassOpt",
    "QuadMassOpt",
    "RotorRadiusOpt",
    "RotorsOpt",
    "TetherLengthOpt",
    "resolve_system",
]

QuadMassOpt = Annotated[
    float | None, typer.Option("--quad-mass", metavar="KG", help="Quadrotor mass m_q (kg) \\[paper: 0.7].")
]
PayloadMassOpt = Annotated[
    float | None, typer.Option("--payload-mass", metavar="KG", help="Payload mass m_p (kg) \\[paper: 0.6].")
]
TetherLengthOpt = Annotated[
    float | None, typer.Option("--tether-length", metavar="M", help="Tether length ℓ (m) \\[paper: 1].")
]
RotorRadiusOpt = Annotated[
    float | None, typer.Option("--rotor-radius", metavar="M", help="Rotor radius r_p (m) \\[paper: 0.1].")
]
RotorsOpt = Annotated[
    int | None, typer.Option("--rotors", metavar="N", help="Rotors per vehicle N_p \\[paper: 4].")
]
AirDensityOpt = Annotated[
    float | None,
    typer.Option("--air-density", metavar="KG_M3", help="Air density ρ (kg/m³) \\[paper: 1.225]."),
]
ParamsOpt = Annotated[
    Path | None,
    typer.Option(
        "--params",
        metavar="FILE.toml",
        help="TOML file whose \\[system] table sets the parameters; flags override it.",
    ),
]


def resolve_system(
    params_file: Path | None, overrides: Mapping[str, float | int | None]
) -> tuple[SystemParams, ParamsFile | None]:
    """The system parameters from a ``--params`` file and flags (flags win).

    Parameters
    ----------
    params_file : Path or None
        The ``--params`` file, if given.
    overrides : Mapping
        ``[system]`` key -> flag value; ``None`` for a flag not given.

    Returns
    -------
    (SystemParams, ParamsFile or None)
        The parameters, and the whole validated file (for its ``[window]`` and
        ``[segmentation]`` tables).

    Raises
    ------
    ConfigError
        A bad ``--params`` file (one sentence naming the file and the key).
    ModelDomainError
        A flag outside the physical domain.
    """
    from ..config import load_params
    from ..model.params import SystemParams

    loaded = None if params_file is None else load_params(params_file)
    base = SystemParams() if loaded is None else loaded.params
    given = {k: v for k, v in overrides.items() if v is not None}
    if not given:
        return base, loaded
    merged: dict[str, Any] = {**base.to_dict(), **given}
    return SystemParams(**merged), loaded
