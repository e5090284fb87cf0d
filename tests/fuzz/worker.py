"""Fuzz worker: runs cases one after the other under a memory and a time limit, reports JSON lines.

Usage: ``python -m tests.fuzz.worker CASES.json START TIMEOUT_S MEM_MB``. Each case
is ``{"id", "kind", "path"}`` with kind ``log`` (:func:`rotequil_logs.ingest.open_log`),
``csv`` (:func:`read_psu_csv`, then the clock alignment of the trace against a
shifted copy of itself) or ``calibration`` (:meth:`Calibration.load`). For each
case the worker prints ``{"id", "event": "start"}`` and then a result line with
``outcome`` one of:

``ok``
    The reader returned (warnings are listed).
``error``
    A :class:`~rotequil_logs.errors.RotequilError` whose message is one printable line.
``crash``
    Anything else: another exception (with where it was raised), a message
    spanning lines or holding control characters, a result that is not
    plausible (a duration beyond ten years without a warning), or the time
    limit.
"""

from __future__ import annotations

import json
import math
import resource
import signal
import sys
import time
import traceback
from pathlib import Path
from typing import Any

#: Longest plausible log duration without a warning, s (ten years).
MAX_DURATION_S = 10 * 365 * 86_400.0


class CaseTimeout(BaseException):
    """The case ran past its time limit (raised from SIGALRM)."""


def _on_alarm(signum: int, frame: Any) -> None:
    raise CaseTimeout


def _where(err: BaseException) -> str:
    frames = traceback.extract_tb(err.__traceback__)
    ours = [f for f in frames if "rotequil_logs" in f.filename]
    f = ours[-1] if ours else (frames[-1] if frames else None)
    if f is None:
        return "?"
    name = f.filename.split("site-packages/")[-1].split("rotequil_logs/")[-1]
    return f"{name}:{f.lineno}"


def _message_ok(text: str) -> bool:
    return "\n" not in text and all(c.isprintable() for c in text)


def run_case(case: dict[str, Any]) -> dict[str, Any]:
    """Run one case in this process and classify the outcome (see the module notes)."""
    import numpy as np

    from rotequil_logs.errors import RotequilError

    kind, path = case["kind"], Path(case["path"])
    out: dict[str, Any] = {"id": case["id"]}
    try:
        if kind == "log":
            from rotequil_logs.ingest import open_log

            log = open_log(path, format=case.get("format"))
            warnings = list(log.warnings)
            out["warnings"] = [w[:300] for w in warnings[:20]]
            bad = [w for w in warnings if not _message_ok(w)]
            if bad:
                return out | {
                    "outcome": "crash",
                    "type": "BadWarning",
                    "where": "warning",
                    "message": bad[0][:300],
                }
            d = float(log.duration_s)
            if not math.isfinite(d) or d < 0 or (d > MAX_DURATION_S and not warnings):
                return out | {
                    "outcome": "crash",
                    "type": "ImplausibleResult",
                    "where": "duration_s",
                    "message": f"duration_s = {d!r} without a warning",
                }
        elif kind == "csv":
            from rotequil_logs.calibration.align import estimate_clock_offset
            from rotequil_logs.calibration.psu_csv import read_psu_csv

            trace = read_psu_csv(path)
            out["warnings"] = [w[:300] for w in trace.warnings[:20]]
            t, i = trace.t_s, trace.current_a
            if t.size >= 4 and np.isfinite(i).sum() >= 4:
                estimate_clock_offset(t, i, t + 1.5, i)
        elif kind == "calibration":
            from rotequil_logs.calibration.record import Calibration

            Calibration.load(path)
        else:
            raise ValueError(f"unknown case kind {kind!r}")
    except RotequilError as err:
        text = str(err)
        if not _message_ok(text):
            return out | {
                "outcome": "crash",
                "type": "BadMessage",
                "where": _where(err),
                "message": text[:300],
            }
        return out | {"outcome": "error", "type": type(err).__name__, "message": text[:300]}
    except CaseTimeout:
        return out | {"outcome": "crash", "type": "Timeout", "where": "time limit", "message": ""}
    except BaseException as err:  # everything else is what the fuzzer looks for
        if isinstance(err, KeyboardInterrupt):
            raise
        return out | {
            "outcome": "crash",
            "type": type(err).__name__,
            "where": _where(err),
            "message": str(err)[:300],
        }
    return out | {"outcome": "ok"}


def _vm_bytes() -> int:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def main(argv: list[str]) -> int:
    cases_file, start, timeout_s, mem_mb = argv[0], int(argv[1]), float(argv[2]), int(argv[3])
    cases = json.loads(Path(cases_file).read_text())
    # import everything a case may need before the limit, so imports are not counted
    import numpy  # noqa: F401
    import scipy.signal  # noqa: F401

    import rotequil_logs.calibration.align
    import rotequil_logs.calibration.psu_csv
    import rotequil_logs.calibration.record
    import rotequil_logs.ingest as ingest

    assert rotequil_logs.calibration.align and rotequil_logs.calibration.psu_csv
    assert rotequil_logs.calibration.record

    for name in ingest.READERS:
        ingest.get_reader(name)
    limit = _vm_bytes() + mem_mb * (1 << 20)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    signal.signal(signal.SIGALRM, _on_alarm)
    for case in cases[start:]:
        print(json.dumps({"id": case["id"], "event": "start"}), flush=True)
        t0 = time.monotonic()
        signal.setitimer(signal.ITIMER_REAL, timeout_s)
        try:
            res = run_case(case)
        except CaseTimeout:
            res = {
                "id": case["id"],
                "outcome": "crash",
                "type": "Timeout",
                "where": "time limit",
                "message": "",
            }
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        res["seconds"] = round(time.monotonic() - t0, 3)
        print(json.dumps(res), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
