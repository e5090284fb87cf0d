"""Run fuzz cases in worker subprocesses (see :mod:`tests.fuzz.worker`) and collect the outcomes."""

from __future__ import annotations

import json
import os
import selectors
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]

#: Per-case limits used by the test suite and the command line.
TIMEOUT_S = 20.0
MEM_MB = 2048


def _run_group(cases: Sequence[dict[str, Any]], timeout_s: float, mem_mb: int) -> list[dict[str, Any]]:
    results: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix="rotequil-fuzz-") as tmp:
        cases_file = Path(tmp) / "cases.json"
        cases_file.write_text(json.dumps(list(cases)))
        start = 0
        # ROTEQUIL_FUZZ_PACKAGE_DIR: a directory holding another rotequil_logs (e.g. an old release)
        # to fuzz instead of this checkout's, e.g. to minimise crashes it had
        other = os.environ.get("ROTEQUIL_FUZZ_PACKAGE_DIR", "")
        cwd = Path(other) if other else REPO
        paths = [str(cwd), str(REPO), os.environ.get("PYTHONPATH", "")]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in paths if p))
        while start < len(cases):
            proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "tests.fuzz.worker",
                    str(cases_file),
                    str(start),
                    str(timeout_s),
                    str(mem_mb),
                ],
                cwd=cwd,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                env=env,
                text=True,
            )
            assert proc.stdout is not None
            sel = selectors.DefaultSelector()
            sel.register(proc.stdout, selectors.EVENT_READ)
            current: str | None = None
            deadline = time.monotonic() + 120.0  # imports
            killed = ""
            while True:
                if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
                    killed = "Hang"  # the worker did not answer in time (a loop the alarm cannot stop)
                    proc.kill()
                    break
                line = proc.stdout.readline()
                if not line:
                    killed = "Killed"
                    break
                msg = json.loads(line)
                if msg.get("event") == "start":
                    current = msg["id"]
                    deadline = time.monotonic() + timeout_s + 15.0
                else:
                    results[msg["id"]] = msg
                    current = None
                    start += 1
                    deadline = time.monotonic() + timeout_s + 15.0
            proc.wait()
            sel.close()
            if start >= len(cases):
                break
            if current is None:  # died between cases (or at import): blame the next case
                current = cases[start]["id"]
            results[current] = {
                "id": current,
                "outcome": "crash",
                "type": killed if killed == "Hang" else f"Killed (exit {proc.returncode})",
                "where": "worker process",
                "message": "",
            }
            start += 1
    return [results.get(c["id"], {"id": c["id"], "outcome": "crash", "type": "Lost"}) for c in cases]


def run_cases(
    cases: Sequence[dict[str, Any]], *, timeout_s: float = TIMEOUT_S, mem_mb: int = MEM_MB, workers: int = 2
) -> list[dict[str, Any]]:
    """Run ``cases`` (dicts with ``id``, ``kind``, ``path``) in ``workers`` subprocesses; results in case order."""
    groups = [list(cases[k::workers]) for k in range(workers)]
    out: list[list[dict[str, Any]]] = [[] for _ in groups]

    def go(k: int) -> None:
        out[k] = _run_group(groups[k], timeout_s, mem_mb) if groups[k] else []

    threads = [threading.Thread(target=go, args=(k,)) for k in range(len(groups))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    by_id = {r["id"]: r for group in out for r in group}
    return [by_id[c["id"]] for c in cases]


def crashes(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The results that are neither ``ok`` nor ``error``."""
    return [r for r in results if r.get("outcome") not in ("ok", "error")]


def summary(results: Sequence[dict[str, Any]]) -> str:
    """One line per crash: id, type, where, message."""
    return "\n".join(
        f"{r['id']}: {r.get('type')} at {r.get('where')}: {r.get('message', '')}" for r in crashes(results)
    )
