"""The campaign summary's four figures as page data: first call in a fresh process, and later calls.

Run: ``python benchmarks/bench_summary_figures.py [--repeat 3] [--calls 5] [--baseline REV]
[--data demo|synth]``.

Each round starts one fresh process per tree (this one and, with ``--baseline``, REV exported
with ``git archive`` to a temporary folder; alternated), which builds the campaign's
:class:`~rotequil_logs.report.data.ReportData` (``demo``: ``pipelines/demo.toml`` as ``run``
builds it; ``synth``: the hand-built campaign of ``tests/report/synth.py``) and then times
``report.campaign._summary_figure`` (what ``run``'s workers call) for each figure in the
report's order: the first call of each in the process (the first figure pays for whatever its
path loads on first use: plotly's template and validators, or the template's JSON) and the
best of ``--calls`` later calls. This tree also times, in its own processes,
``figure_data(<the plotly Figure>)``, the plotly path its public ``*_figure`` functions give. Times are best over ``--repeat``
rounds. Not a test: nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# runs in the tree given as argv[1]; prints one JSON line {figure: [first call s, best later call s]}
_CHILD = r"""
import json, sys, time
from functools import partial
from pathlib import Path

tree, which, calls, method = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
sys.path.insert(0, tree)
from rotequil_logs.report.campaign import _SUMMARY, _summary_figure

if which == "demo":
    from rotequil_logs.config import load_pipeline
    from rotequil_logs.pipeline import prepare_flight, run_campaign
    from rotequil_logs.report.build import report_data_from_campaign
    from rotequil_logs.report.data import MAX_POINTS

    pipeline = Path(tree) / "pipelines" / "demo.toml"
    cfg = load_pipeline(pipeline)
    result = run_campaign(
        cfg, prepare=partial(prepare_flight, store=False, display_points=MAX_POINTS), keep_logs=False
    )
    data = report_data_from_campaign(result, config=cfg, pipeline=pipeline)
else:
    from tests.report.synth import report_data

    data = report_data()

def timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0

if method == "plotly":
    from rotequil_logs.report import figures
    from rotequil_logs.report.page import figure_data

    make = lambda b: figure_data(getattr(figures, b)(data))
else:
    make = lambda b: _summary_figure(b, data)
first = {b: timed(lambda: make(b)) for _, b, _ in _SUMMARY}
later = {b: min(timed(lambda: make(b)) for _ in range(calls)) for _, b, _ in _SUMMARY}
print(json.dumps({b: [first[b], later[b]] for b in first}))
"""


def _run(tree: Path, data: str, calls: int, method: str) -> dict[str, list[float]]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONDONTWRITEBYTECODE")}
    args = [sys.executable, "-c", _CHILD, str(tree), data, str(calls), method]
    done = subprocess.run(args, capture_output=True, text=True, env=env, cwd=tree, check=True)
    result: dict[str, list[float]] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def main(argv: list[str] | None = None) -> int:
    """Time the summary figures; print a table."""
    ap = argparse.ArgumentParser(description="The campaign summary's figures as page data, timed.")
    ap.add_argument("--repeat", type=int, default=3, help="fresh-process rounds per tree (best taken)")
    ap.add_argument("--calls", type=int, default=5, help="later calls per figure in each process")
    ap.add_argument("--baseline", metavar="REV", help="also time this revision, alternated")
    ap.add_argument("--data", choices=("demo", "synth"), default="demo")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-summary-") as tmp:
        #: (label, tree, method): "summary" is ``_summary_figure``, "plotly" ``figure_data`` of the Figure
        runs = [
            ("this tree, _summary_figure", REPO, "summary"),
            ("this tree, figure_data(*_figure)", REPO, "plotly"),
        ]
        if a.baseline:
            base = Path(tmp) / "baseline"
            base.mkdir()
            archive = subprocess.run(
                ["git", "-C", str(REPO), "archive", a.baseline], capture_output=True, check=True
            ).stdout
            subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
            for so in REPO.glob("_rotequil_speedups*.so"):
                shutil.copy2(so, base / so.name)
            runs.append((f"{a.baseline}, _summary_figure", base, "summary"))
        best: dict[str, dict[str, list[float]]] = {}
        for _ in range(a.repeat):
            for label, tree, method in runs:
                figs = _run(tree, a.data, a.calls, method)
                if label in best:
                    figs = {
                        b: [min(x, y) for x, y in zip(best[label][b], t, strict=True)]
                        for b, t in figs.items()
                    }
                best[label] = figs
    print(f"{a.data} campaign, best of {a.repeat} fresh processes; later calls: best of {a.calls}")
    print(f"{'tree, path':<38} {'figure':<32} {'first ms':>9} {'later ms':>9}")
    for label, figs in best.items():
        for b, (first, later) in figs.items():
            print(f"{label:<38} {b:<32} {1e3 * first:>9.1f} {1e3 * later:>9.1f}")
        total = [sum(t[i] for t in figs.values()) for i in (0, 1)]
        print(f"{label:<38} {'all four':<32} {1e3 * total[0]:>9.1f} {1e3 * total[1]:>9.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
