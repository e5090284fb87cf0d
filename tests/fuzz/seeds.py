"""Seed logs for fuzzing: real third-party logs, the bench CSVs and the simulated sample logs, by format."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared"
#: Seeds larger than this are left out of the quick run (they take seconds per case).
QUICK_MAX_BYTES = 1_200_000


def log_seeds(*, max_bytes: int | None = None) -> dict[str, list[Path]]:
    """Format name -> seed logs (files; ROS 2 bags as directories), as :func:`guess_format` names them.

    Every registered reader's format appears as a key; a registered format
    with no seed gets an empty list (the test suite fails on it).
    """
    from rotequil_logs.errors import RotequilError
    from rotequil_logs.ingest import READERS, guess_format

    roots = [
        SHARED / "real_logs",
        REPO / "sample_data" / "formats",
        REPO / "sample_data" / "campaign" / "logs",
    ]
    candidates: list[Path] = []
    for root in roots:
        if not root.is_dir():
            continue
        for p in sorted(root.rglob("*")):
            if p.name in ("truth.json", "MANIFEST.md", "facts.json") or any(
                q.name == "metadata.yaml" for q in ([p.parent] if p.is_file() else [])
            ):
                continue
            if (p.is_dir() and (p / "metadata.yaml").is_file()) or (
                p.is_file() and not (p.parent / "metadata.yaml").is_file()
            ):
                candidates.append(p)
    out: dict[str, list[Path]] = defaultdict(list)
    for p in candidates:
        size = sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) if p.is_dir() else p.stat().st_size
        if max_bytes is not None and size > max_bytes:
            continue
        try:
            fmt = guess_format(p)
        except RotequilError:
            continue
        out[fmt].append(p)
    return {name: sorted(out.get(name, [])) for name in READERS} | {
        k: v for k, v in out.items() if k not in READERS
    }


def csv_seeds() -> list[Path]:
    """The bench CSV layouts plus the simulated supply logs."""
    found = sorted((SHARED / "bench_csv").glob("*.csv"))
    found += sorted((REPO / "sample_data" / "campaign" / "calibration").rglob("*.csv"))
    return found
