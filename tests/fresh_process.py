"""Running Python, or the CLI, in a fresh interpreter: what a test of imports or start-up needs.

A test of what a command imports must not run in pytest's process, which has
imported everything already. Both helpers put this checkout (and so
``tests``) first on the child's path.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# run the CLI as `python -m rotequil_logs` would, then note its exit code and the top-level modules it holds
_CLI = """
import json, runpy, sys
out, args = sys.argv[1], sys.argv[2:]
sys.argv = ["rotequil_logs", *args]
try:
    runpy.run_module("rotequil_logs", run_name="__main__", alter_sys=True)
except SystemExit as stop:
    code = stop.code
else:
    code = 0
roots = sorted({m.split(".")[0] for m in sys.modules})
with open(out, "w") as fh:
    json.dump({"code": code, "roots": roots}, fh)
"""


def run_python(script: str, *args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``python -c script *args`` in a fresh interpreter importing this checkout; its output captured."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), *sys.path])}
    return subprocess.run(
        [sys.executable, "-c", script, *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        check=False,
    )


def run_cli(tmp_path: Path, args: list[str]) -> tuple[subprocess.CompletedProcess[str], list[str]]:
    """``rotequil-logs *args`` in a fresh interpreter (asserted to exit 0): the process and the top-level modules it held."""
    probe = tmp_path / "modules.json"
    run = run_python(_CLI, probe, *args)
    result = json.loads(probe.read_text())
    assert result["code"] == 0, run.stderr
    return run, list(result["roots"])
