"""``python -m tests.fuzz [--cases N] [--seed S] [--all-seeds] [--save]``: a longer fuzzing campaign.

Runs N mutants per format (every registered reader and the bench CSV reader),
prints every crash, and with ``--save`` minimises each distinct crash into
``tests/data/regressions/`` (where ``tests/fuzz/test_regressions.py`` picks it up).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from .campaign import crash_report, minimise, run_campaign, save_regression
from .harness import crashes
from .seeds import QUICK_MAX_BYTES


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.fuzz", description=__doc__)
    ap.add_argument("--cases", type=int, default=200, help="mutants per format (default 200)")
    ap.add_argument("--seed", type=int, default=int(time.time()) % 100_000, help="random seed")
    ap.add_argument("--all-seeds", action="store_true", help="also use the large seed logs (slower)")
    ap.add_argument("--save", action="store_true", help="minimise crashes into tests/data/regressions/")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="rotequil-fuzz-") as tmp:
        t0 = time.monotonic()
        cases, results, changed = run_campaign(
            Path(tmp),
            per_format=args.cases,
            seed=args.seed,
            max_seed_bytes=None if args.all_seeds else QUICK_MAX_BYTES,
            workers=args.workers,
        )
        bad = crashes(results)
        print(
            f"seed {args.seed}: {len(cases)} cases in {time.monotonic() - t0:.0f} s, "
            f"{sum(r['outcome'] == 'ok' for r in results)} ok, {sum(r['outcome'] == 'error' for r in results)} "
            f"errors, {len(bad)} crashes, {len(changed)} sources changed"
        )
        if bad:
            print(crash_report(cases, results))
        if args.save and bad:
            by_id = {c.id: c for c in cases}
            seen: set[tuple[str, str]] = set()
            for r in bad:
                sig = (str(r.get("type")), str(r.get("where")))
                if sig in seen:
                    continue
                seen.add(sig)
                case = by_id[r["id"]]
                data = minimise(case, r, Path(tmp))
                print("saved", save_regression(case, data, r))
        return 1 if bad or changed else 0


if __name__ == "__main__":
    sys.exit(main())
