"""Every command in the README runs: the two set-up lines first, then the tour, in a scratch directory."""

from __future__ import annotations

import glob
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```(bash|python|console)\n(.*?)```", README, flags=re.S)
#: The blocks of the set-up and the tour: everything before "## Sample data" (whose command regenerates them).
TOUR = len(re.findall(r"```(bash|python|console)\n(.*?)```", README.split("\n## Sample data")[0], flags=re.S))


def _cli() -> list[str]:
    exe = Path(sys.executable).with_name("rotequil-logs")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "rotequil_logs"]


def test_readme_starts_with_the_two_setup_commands() -> None:
    first, second = BLOCKS[0], BLOCKS[1]
    for kind, body in (first, second):
        assert kind == "bash"
        assert len(body.strip().splitlines()) == 1, "each set-up command is one line"
    assert "pip install -q ." in first[1] and first[1].strip().endswith("rotequil-logs demo")
    assert "pip install '.[test]'" in second[1] and "pytest" in second[1]
    # CI runs exactly the README's test command
    assert second[1].strip() in (REPO / ".ci" / "run").read_text(encoding="utf-8")


def _digests(root: Path) -> dict[str, str]:
    """SHA-256 of every bundled file (sample data, calibration records, pipelines) under ``root``."""
    import hashlib

    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for d in ("sample_data", "calibration", "pipelines")
        for p in sorted((root / d).rglob("*"))
        if p.is_file()
    }


def test_every_readme_command_runs(tmp_path: Path) -> None:
    shutil.copytree(REPO / "sample_data", tmp_path / "sample_data")
    shutil.copytree(REPO / "calibration", tmp_path / "calibration", ignore=shutil.ignore_patterns("*.html"))
    shutil.copytree(REPO / "pipelines", tmp_path / "pipelines")
    bundled = _digests(tmp_path)
    env = {**os.environ, "COLUMNS": "120"}
    ran = 0
    for i, (kind, body) in enumerate(BLOCKS):
        if i == TOUR:
            assert _digests(tmp_path) == bundled, "the README's tour changed a bundled file"
        if kind == "python":
            code = body
            out = subprocess.run(
                [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env
            )
            assert out.returncode == 0, f"README python block failed:\n{code}\n{out.stderr}"
            ran += 1
            continue
        lines = body.strip().splitlines()
        if kind == "console":  # a shown session: run the "$ " lines
            lines = [ln[2:] for ln in lines if ln.startswith("$ ")]
        for line in lines:
            for part in (p.strip() for p in line.split("&&")):
                argv = shlex.split(part)
                if not argv or (argv[0] in {"python3", ".", "pip"} and "rotequil_logs" not in part):
                    continue  # environment set-up: exercised by .ci/run itself
                if argv[:3] == ["python", "-m", "pytest"]:
                    continue  # that is this test suite
                if argv[0] == "rotequil-logs":
                    argv = _cli() + argv[1:]
                elif argv[0] == "python":
                    argv = [sys.executable, *argv[1:]]
                else:
                    pytest.fail(f"README command not covered by this test: {part}")
                argv = [
                    x
                    for a in argv
                    for x in (sorted(glob.glob(a, root_dir=tmp_path)) or [a] if "*" in a else [a])
                ]
                out = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, env=env)
                assert out.returncode == 0, f"{part}\n{out.stderr}"
                ran += 1
    assert 2 < TOUR < len(BLOCKS) and ran >= 4
    assert (tmp_path / "rotequil-demo" / "report.html").is_file()  # the first command's report
