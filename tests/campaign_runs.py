"""Helpers for tests that run whole campaigns and compare what two runs wrote."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

#: When a report page was made (the only part of it that differs between two runs).
MADE_AT = re.compile(r"20\d\d-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00")


def run_json(pipeline: Path, tmp_path: Path, tag: str, *extra: str) -> dict[str, Any]:
    """``rotequil-logs run PIPELINE --json`` in a fresh process, store and page under ``tmp_path/tag``.

    Returns its JSON document without ``report`` (the page's path, which differs by ``tag``).
    """
    args = ["run", str(pipeline), "--store", str(tmp_path / tag), "--out", str(tmp_path / f"{tag}.html")]
    res = subprocess.run(
        [sys.executable, "-m", "rotequil_logs", *args, "--json", *extra],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        check=False,
    )
    assert res.returncode == 0, res.stderr
    doc: dict[str, Any] = json.loads(res.stdout)
    return {k: v for k, v in doc.items() if k != "report"}


def page_without_time(path: Path) -> str:
    """A report page with the time it was made blanked out."""
    return MADE_AT.sub("T", path.read_text(encoding="utf-8"))


def stored_bytes(store_dir: Path) -> dict[str, bytes]:
    """Every file of every stored flight, by ``<flight id>/<file>`` (the folder's random version dropped)."""
    out = {}
    for folder in sorted((store_dir / "flights").iterdir()):
        fid = folder.name.rsplit(".", 1)[0]
        for f in sorted(folder.glob("*.parquet")):
            out[f"{fid}/{f.name}"] = f.read_bytes()
    return out
