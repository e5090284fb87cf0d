"""The CLI answers a bad file with one sentence and exit code 2; ``--debug`` shows the traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tests.robust import builders as b

REPO = Path(__file__).resolve().parents[2]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.pop("ROTEQUIL_DEBUG", None)
    return subprocess.run(
        [sys.executable, "-m", "rotequil_logs", *args], capture_output=True, text=True, env=env, timeout=120
    )


def _bad_log(tmp_path: Path) -> Path:
    base = b.dataflash_log([1_000_000, 2_000_000])
    bad = tmp_path / "bad.bin"
    bad.write_bytes(base[:89] + b.df_fmt(133, 0, "ZERO", "Q\x07\n", "TimeUS") + base[89:])
    return bad


def test_user_error_is_one_sentence_without_control_bytes(tmp_path: Path) -> None:
    res = _run("info", str(_bad_log(tmp_path)))
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert "Traceback" not in res.stderr
    assert all(c.isprintable() for c in lines[0])
    assert "\\x07" in lines[0]


def test_debug_shows_the_traceback(tmp_path: Path) -> None:
    res = _run("--debug", "info", str(_bad_log(tmp_path)))
    assert res.returncode != 0
    assert "Traceback (most recent call last)" in res.stderr
    assert "CorruptLogError" in res.stderr


def test_fifo_is_refused_not_waited_on(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.ulg"
    os.mkfifo(fifo)
    res = _run("info", str(fifo))
    assert res.returncode == 2
    assert "FIFO" in res.stderr
