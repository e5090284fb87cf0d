"""Fixed per-file costs of reading: ``open_log`` called several times on one file in one process.

The first call pays what a process pays once (mapping parse, rosbags' type
parsing and code generation); the later calls show what every further file of
an ``ingest a b c`` or a ``run --jobs 1`` campaign pays. Printed per checkout:
wall and CPU time of the first call and the best later call (CPU time counts
every thread, so a digest computed alongside the decoding shows in wall time
only). With ``--baseline CHECKOUT`` the other checkout is timed in alternation,
each in its own process.

Usage::

    python benchmarks/bench_fixed.py /tmp/hf25/big.bag /tmp/hf25/mcap.mcap --calls 6 --rounds 3 \\
        --baseline /tmp/base-fixed
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def calls(path: Path, n: int) -> list[tuple[float, float]]:
    """Wall and CPU seconds of ``n`` ``open_log`` calls on ``path`` in this process, after the imports."""
    import rotequil_logs.ingest.fast.mcap
    import rotequil_logs.ingest.fast.rosbag1  # noqa: F401
    from rotequil_logs.ingest import READERS, get_reader, open_log

    for name in READERS:  # open_log sniffs with every adapter in turn: their imports come first
        get_reader(name)
    out = []
    for _ in range(n):
        t, c = time.perf_counter(), time.process_time()
        open_log(path, engine="fast")
        out.append((time.perf_counter() - t, time.process_time() - c))
    return out


def _sub(repo: Path, path: Path, n: int) -> list[tuple[float, float]]:
    env = {**os.environ, "PYTHONPATH": str(repo)}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    done = subprocess.run(
        [sys.executable, __file__, "--one", str(path), str(n)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return [tuple(x) for x in json.loads(done.stdout)]  # type: ignore[misc]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path)
    ap.add_argument("--calls", type=int, default=6, help="open_log calls per process (default 6)")
    ap.add_argument("--rounds", type=int, default=3, help="processes per checkout, alternating (default 3)")
    ap.add_argument("--baseline", type=Path, help="another checkout, timed in alternation")
    ap.add_argument("--one", nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(calls(Path(a.one[0]), int(a.one[1]))))
        return 0
    missing = [f for f in a.files if not f.exists()]
    if not a.files or missing:
        print(
            f"no such file: {missing or 'none given'} (bench_ros.py --workdir DIR writes them)",
            file=sys.stderr,
        )
        return 2
    repos = [("this", REPO)] + ([("baseline", a.baseline.resolve())] if a.baseline else [])
    print(
        f"{'file':12} {'checkout':9} {'first s':>8} {'cpu s':>7} {'next s':>8} {'cpu s':>7}  (best of {a.rounds})"
    )
    for path in a.files:
        best: dict[str, dict[str, Any]] = {}
        for _ in range(max(1, a.rounds)):
            for label, repo in repos:
                r = _sub(repo, path, max(2, a.calls))
                first, rest = r[0], min(r[1:])
                b = best.setdefault(label, {"first": first, "next": rest})
                b["first"] = min(b["first"], first)
                b["next"] = min(b["next"], rest)
        for label, b in best.items():
            print(
                f"{path.name:12} {label:9} {b['first'][0]:8.3f} {b['first'][1]:7.3f} "
                f"{b['next'][0]:8.3f} {b['next'][1]:7.3f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
