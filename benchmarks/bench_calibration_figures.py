"""The calibration figures: a spec drawn without plotly against plotly's figure, first call and later calls.

Run: ``python benchmarks/bench_calibration_figures.py [--repeat 3] [--calls 20] [--baseline REV]``.

Two figures: ``fit``, the report's calibration figure of a record
(``calibration/quad1.json``; what every report worker builds), and ``bench``,
the ``calibrate`` page's three-panel figure of the sample campaign's quad1
bench test (calibrated in the child, untimed). Each is made as page data by
each method:

- ``spec``: ``page_figure(*_figure_spec(...))``, what the report and the page do now;
- ``plotly``: ``figure_data(*_figure(...))``, plotly's validated ``Figure`` of the same spec;
- ``baseline`` (with ``--baseline REV``): ``figure_data(*_figure(...))`` of REV's
  ``rotequil_logs/calibration/page.py`` (``make_subplots`` and ``add_trace``), loaded
  from ``git show`` into the current package.

Every (figure, method) runs in a fresh process that has already imported
what a report worker has (the package, the page layer): it times the first
call (plotly's imports, template and validators included where the method
uses them), then ``--calls`` more. The methods alternate, ``--repeat``
rounds; printed: the best first call and the best median of the later
calls. Not a test: nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]

_CHILD = r"""
import importlib.util, json, statistics, sys, time
from pathlib import Path
figure, method, calls, baseline = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
repo = Path(sys.argv[5])
from rotequil_logs.calibration import Calibration, calibrate_bench, read_psu_csv, reported_current_from_log
from rotequil_logs.calibration import page
from rotequil_logs.report.page import figure_data
from rotequil_logs.report.plotly_json import page_figure
if figure == "fit":
    arg = Calibration.load(repo / "calibration" / "quad1.json")
else:
    from rotequil_logs.ingest import open_log
    d = repo / "sample_data" / "campaign" / "calibration" / "bench" / "quad1"
    arg = calibrate_bench(reported_current_from_log(open_log(d / "quad1_bench.ulg")),
                          read_psu_csv(d / "quad1_psu.csv"), vehicle="quad1")
name = "calibration_fit_figure" if figure == "fit" else "calibration_figure"
if method == "spec":
    spec = getattr(page, name + "_spec")
    make = lambda: page_figure(spec(arg))
elif method == "plotly":
    fn = getattr(page, name)
    make = lambda: figure_data(fn(arg))
else:
    loader = importlib.util.spec_from_file_location("rotequil_logs.calibration._baseline_page", baseline)
    old = importlib.util.module_from_spec(loader)
    loader.loader.exec_module(old)
    fn = getattr(old, name)
    make = lambda: figure_data(fn(arg))
t0 = time.perf_counter()
make()
first = time.perf_counter() - t0
later = []
for _ in range(calls):
    t0 = time.perf_counter()
    make()
    later.append(time.perf_counter() - t0)
print(json.dumps({"first": first, "later": statistics.median(later),
                  "plotly": any(m.split(".")[0] == "plotly" for m in sys.modules)}))
"""


def _child(figure: str, method: str, calls: int, baseline: str) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, figure, method, str(calls), baseline, str(REPO)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
        cwd=REPO,
    )
    result: dict[str, Any] = json.loads(out.stdout)
    return result


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--repeat", type=int, default=3, help="rounds of fresh processes per method")
    ap.add_argument("--calls", type=int, default=20, help="later calls timed after the first")
    ap.add_argument("--baseline", metavar="REV", help="also time REV's calibration/page.py, alternated")
    a = ap.parse_args(argv[1:])
    methods = ["spec", "plotly"] + (["baseline"] if a.baseline else [])
    with tempfile.TemporaryDirectory() as work:
        baseline = ""
        if a.baseline:
            source = subprocess.run(
                ["git", "-C", str(REPO), "show", f"{a.baseline}:rotequil_logs/calibration/page.py"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
            baseline = str(Path(work) / "baseline_page.py")
            Path(baseline).write_text(source, encoding="utf-8")
        runs: dict[tuple[str, str], list[dict[str, Any]]] = {}
        for _ in range(a.repeat):
            for figure in ("fit", "bench"):
                for method in methods:
                    runs.setdefault((figure, method), []).append(_child(figure, method, a.calls, baseline))
    print(f"{'figure':<7} {'method':<9} {'first call s':>13} {'later calls s':>14} {'plotly imported':>16}")
    for (figure, method), results in runs.items():
        first = min(r["first"] for r in results)
        later = min(r["later"] for r in results)
        print(f"{figure:<7} {method:<9} {first:>13.4f} {later:>14.4f} {results[0]['plotly']!s:>16}")
    print(f"(best of {a.repeat} fresh processes; later calls: the median of {a.calls}, best process)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
