"""The bundled sample data, written by the simulator.

``sample_data/`` holds (kept under ~5 MB):

``campaign/``
    A small paper-style campaign (PX4 ULog): static and ω* flights at β = 45° and
    60° with both vehicles, 20 s hovers, motion capture at 10 Hz, the bench
    motor test and supply CSV of each vehicle, a pipeline TOML and ``truth.json``
    files (see :mod:`rotequil_logs.sim.campaign`).
``formats/<dir>/``
    One short static flight of quad1 at β = 45° in every other format the
    ingesters read (DataFlash in ``bin/``, tlog, MCAP, ROS 1 bag in ``bag/``,
    ROS 2 bag), each with its ``truth.json`` (see :data:`OTHER_FORMATS`).

Regenerate with ``python -m rotequil_logs.sim.sample sample_data``; beside a
``pipelines/`` and a ``calibration/`` directory (the repository's layout) that also
rewrites ``pipelines/demo.toml``, the sample campaign with the bundled calibration
records (:func:`bundled_pipeline_toml`): what ``rotequil-logs demo`` runs.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path

from ..atomic import write_text_atomic
from ..config import load_pipeline
from ..vocab import FormatName
from .campaign import pipeline_toml, write_campaign
from .export import export_flight
from .flight import simulate_flight
from .powertrain import default_vehicles

__all__ = ["CAMPAIGN_BETAS_DEG", "OTHER_FORMATS", "bundled_pipeline_toml", "write_sample_data"]

#: Tether angles of the sample campaign, deg.
CAMPAIGN_BETAS_DEG = (45.0, 60.0)
#: Directory under ``formats/`` -> the format written there (the campaign itself is ULog). The
#: directories keep the names of the files' suffixes (``bin``, ``bag``) that paths in docs use.
OTHER_FORMATS: Mapping[str, FormatName] = {
    "bin": "dataflash",
    "tlog": "tlog",
    "mcap": "mcap",
    "bag": "ros1",
    "ros2": "ros2",
}
_SEED = 7


def write_sample_data(out_dir: str | Path) -> list[Path]:
    """Write the bundled sample data into ``out_dir`` (its ``campaign/`` and ``formats/`` are replaced).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out = Path(out_dir)
    for sub in ("campaign", "formats"):
        shutil.rmtree(out / sub, ignore_errors=True)
    write_campaign(
        out / "campaign",
        CAMPAIGN_BETAS_DEG,
        format="ulog",
        duration_hover_s=20.0,
        mocap=True,
        mocap_rate_hz=10.0,
        seed=_SEED,
    )
    sim = simulate_flight("static", 45.0, hover_s=5.0, seed=_SEED, vehicles=default_vehicles(), mocap=None)
    for directory, fmt in OTHER_FORMATS.items():
        export_flight(
            sim, out / "formats" / directory, format=fmt, vehicles=["quad1"], mocap=False, last_s=5.0
        )
    return sorted(p for p in out.rglob("*") if p.is_file())


def bundled_pipeline_toml(
    sample_dir: str | Path, pipelines_dir: str | Path, calibration_dir: str | Path
) -> str:
    """The sample campaign's pipeline for ``pipelines_dir``, with the records in ``calibration_dir``.

    Parameters
    ----------
    sample_dir : path-like
        The sample data (written by :func:`write_sample_data`).
    pipelines_dir : path-like
        Where the pipeline TOML goes; its paths are written relative to it.
    calibration_dir : path-like
        Holds ``<vehicle>.json`` for every vehicle of the campaign.

    Returns
    -------
    str
        The pipeline TOML (flights, system and window as in the sample's own pipeline).
    """
    source = Path(sample_dir) / "campaign" / "pipelines" / "campaign.toml"
    cfg = load_pipeline(source, check_files=False)
    base = Path(pipelines_dir).resolve()

    def rel(path: Path) -> str:
        return Path(os.path.relpath(path.resolve(), base)).as_posix()

    flights = [
        {
            "name": f.name,
            "mode": f.mode,
            "beta_deg": f.beta_deg,
            "logs": {k: [rel(p) for p in paths] for k, paths in f.logs.items()},
        }
        for f in cfg.flights
    ]
    return pipeline_toml(
        name=f"demo: {cfg.campaign.name}",
        system=cfg.params.to_dict(),
        vehicles=[(v.name, rel(Path(calibration_dir) / f"{v.name}.json")) for v in cfg.vehicles],
        flights=flights,
        last_s=cfg.window.last_s or 20.0,
        report=rel(base.parent / "rotequil-demo" / "report.html"),
        comments=[
            "The bundled demo campaign, what `rotequil-logs demo` runs; paths are relative to this file.",
            "Written by python -m rotequil_logs.sim.sample: the sample campaign (sample_data/campaign:",
            "static and rotating flights at beta 45 and 60 deg, two quadrotors, motion capture) with the",
            "calibration records fitted to its bench (calibration/). Run it with: rotequil-logs run pipelines/demo.toml",
        ],
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m rotequil_logs.sim.sample [OUT]``: write the sample data into ``OUT`` (``sample_data``).

    Beside a ``pipelines/`` and a ``calibration/`` directory (the repository's
    layout) it also rewrites ``pipelines/demo.toml``. ``--help`` only prints
    the usage (it used to be taken for the output folder's name).
    """
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m rotequil_logs.sim.sample",
        description="Write the bundled sample data (and, in the repository, pipelines/demo.toml).",
    )
    parser.add_argument("out", nargs="?", default="sample_data", help="output folder (default: sample_data)")
    out = Path(parser.parse_args(argv).out)
    files = write_sample_data(out)
    size = sum(p.stat().st_size for p in files)
    print(f"wrote {len(files)} files, {size / 1e6:.2f} MB")
    pipelines, calibration = out.parent / "pipelines", out.parent / "calibration"
    if pipelines.is_dir() and calibration.is_dir():
        target = pipelines / "demo.toml"
        write_text_atomic(target, bundled_pipeline_toml(out, pipelines, calibration))
        print(f"wrote {target}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
