"""benchmarks/bench_ingest.py without its inputs says which are missing and exits 2 (it is never timed here)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "benchmarks" / "bench_ingest.py"


def _run(script: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(
        [sys.executable, str(script), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )


def test_a_named_log_that_does_not_exist(tmp_path: Path) -> None:
    out = _run(SCRIPT, str(tmp_path / "nope.ulg"), str(tmp_path / "gone.bin"), cwd=tmp_path)
    assert out.returncode == 2
    assert out.stdout == ""  # no empty table
    assert f"no such log: {tmp_path / 'nope.ulg'}, {tmp_path / 'gone.bin'}" in out.stderr
    assert "Traceback" not in out.stderr


def test_default_folder_missing_or_empty(tmp_path: Path) -> None:
    checkout = tmp_path / "checkout"
    (checkout / "benchmarks").mkdir(parents=True)
    script = shutil.copy(SCRIPT, checkout / "benchmarks" / "bench_ingest.py")
    root = tmp_path / "shared" / "real_logs"

    out = _run(Path(script), cwd=tmp_path)
    assert out.returncode == 2 and out.stdout == ""
    assert f"no logs to measure: {root} does not exist" in out.stderr
    assert "python benchmarks/bench_ingest.py LOG" in out.stderr

    (root / "ulog").mkdir(parents=True)
    (root / "ulog" / "README.txt").write_text("not a log\n", encoding="utf-8")
    out = _run(Path(script), cwd=tmp_path)
    assert out.returncode == 2 and out.stdout == ""
    assert f"no logs to measure: {root} holds no .ulg" in out.stderr


def test_stages_breaks_one_ingest_into_its_stages(tmp_path: Path, real_logs: Path) -> None:
    out = _run(SCRIPT, "--stages", str(real_logs / "ulog" / "sample.ulg"), cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    names = [line.split("  ")[0] for line in lines[2:]]
    assert [n.split(" (")[0] for n in names] == [
        "read",
        "calibrate",
        "kinematics",
        "segment",
        "windows",
        "summary",
        "store",
    ]
    assert list(tmp_path.iterdir()) == []  # the store went to a temporary directory


def test_stages_without_a_log(tmp_path: Path) -> None:
    out = _run(SCRIPT, "--stages", cwd=tmp_path)
    assert out.returncode == 2 and out.stdout == ""
    assert "--stages needs a LOG" in out.stderr
    out = _run(SCRIPT, "--stages", str(tmp_path / "nope.ulg"), cwd=tmp_path)
    assert out.returncode == 2 and "no such log" in out.stderr
