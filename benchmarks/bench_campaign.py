"""The sample campaign with ``--jobs 1`` and ``--jobs 2``: the whole command, its stages, and ``info``.

Run: ``python benchmarks/bench_campaign.py [--repeat 3] [--baseline REV] [--only run,after,paper,stages,store,info,commands]``.

1. ``run``: the whole command ``rotequil-logs run pipelines/demo.toml --store DIR
   --out FILE --jobs J`` in a fresh process (bytecode cached, as an installed
   package runs), ``--jobs 1`` and ``--jobs 2`` alternated, ``--repeat`` times
   each; prints every wall time, the best, the speed-up of the bests, and the
   CPU seconds of the command and its workers (``os.wait4``) with peak RSS.
2. ``stages``: one fresh process per job count, timing with ``perf_counter``
   the start-up imports, the flights (``run_campaign`` with the workers
   encoding Parquet and reducing traces), the store's commits (``Store.put_many``,
   wherever they ran: inside the flights, or in the store thread beside the
   report), the report's figures and the page.
3. ``store``: the store alone in one process, on the campaign's flight results
   (processed once, with the workers' preparation): every flight put one by one
   (``store_flight``) against all of them in one ``store_flights`` batch, into a
   new store and again replacing every flight, alternated, ``--repeat`` times.
4. ``info``: ``rotequil-logs info LOG`` on the sample ULog and DataFlash logs,
   ``--repeat`` runs each.
5. ``after``: ``run_pipeline`` in a fresh process that first imported every module the command
   imports (listed from a run of each job count), ``--jobs`` 1 and 2 alternated: the campaign's own
   work, first-use costs and the workers' overhead, without the imports.
6. ``paper``: the whole ``run`` command on a paper-sized campaign written by ``simulate-campaign``
   with its defaults (5 β × static and rotating, 40 s hovers, 20 vehicle flights) and calibrated
   on its own bench data, ``--jobs`` 1 and 2 alternated.
7. ``commands``: the other page-writing commands, whole: ``rotequil-logs report
   pipelines/demo.toml --store DIR`` (the report again from a store the tree's own ``run``
   wrote, no log read) and ``rotequil-logs calibrate`` of the sample bench (quad1), with its
   record and page.

``--baseline REV`` also runs (1), (4) and (7) on a checkout of REV (``git worktree``
in a temporary folder), alternated with the current tree in the same loop, so
both share the machine's noise. The pipeline is the one the sample generator
writes (``python -m rotequil_logs.sim.sample``); it must exist. Not a test:
nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "demo.toml"
INFO_LOGS = (
    REPO / "sample_data" / "campaign" / "logs" / "static_b45" / "static_b45_quad1.ulg",
    REPO / "sample_data" / "formats" / "bin" / "static_b45_quad1.bin",
)

_STAGES = r"""
import json, resource, shutil, sys, time
T = time.perf_counter
t0 = T()
from pathlib import Path
import rotequil_logs.cli.run as run_cli
import rotequil_logs.pipeline as pipeline
import rotequil_logs.report.campaign as campaign
import rotequil_logs.store as store_mod
marks = {}
spent = {"store_s": 0.0}
put_many = store_mod.Store.put_many
def timed_put_many(self, *a, **k):
    s = T()
    try:
        return put_many(self, *a, **k)
    finally:
        spent["store_s"] += T() - s
store_mod.Store.put_many = timed_put_many
# module.name wrapped to note when each call starts (marks[before]) and ends (marks[after])
def mark(module, name, before, after):
    fn = getattr(module, name)
    def marked(*a, **k):
        marks[before] = T()
        out = fn(*a, **k)
        marks[after] = T()
        return out
    setattr(module, name, marked)
mark(pipeline, "run_campaign", "start", "flights")
mark(campaign, "_figures", "report_start", "figures")
jobs, folder = int(sys.argv[1]), Path(sys.argv[2])
shutil.rmtree(folder, ignore_errors=True)
run_cli.run_pipeline(Path(sys.argv[3]), store=folder / "store", out=folder / "report.html", json_out=False, jobs=jobs)
end = T()
me, ch = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({
    "imports_s": marks["start"] - t0,
    "flights_and_store_s": marks["flights"] - marks["start"],
    "store_commits_s": spent["store_s"],
    "fits_and_report_data_s": marks["report_start"] - marks["flights"],
    "figures_s": marks["figures"] - marks["report_start"],
    "page_and_summary_s": end - marks["figures"],
    "total_s": end - t0,
    "cpu_parent_s": me.ru_utime + me.ru_stime,
    "cpu_workers_s": ch.ru_utime + ch.ru_stime,
}))
"""


_STORE = r"""
import json, shutil, sys, time
from functools import partial
from pathlib import Path
from rotequil_logs.config import load_pipeline
from rotequil_logs.pipeline import prepare_flight, run_campaign, store_flight, store_flights
from rotequil_logs.report.data import MAX_POINTS
from rotequil_logs.store import Store
import duckdb  # noqa: F401  (imported before timing, as run's store thread does)
T = time.perf_counter
repeat, folder = int(sys.argv[1]), Path(sys.argv[2])
cfg = load_pipeline(Path(sys.argv[3]))
prepare = partial(prepare_flight, store=True, display_points=MAX_POINTS)
flights = run_campaign(cfg, jobs=1, prepare=prepare, keep_logs=False).flights
out = {"each_new_s": [], "batch_new_s": [], "each_again_s": [], "batch_again_s": []}
for i in range(repeat):
    for kind in ("each", "batch"):
        root = folder / f"{kind}-{i}"
        shutil.rmtree(root, ignore_errors=True)
        for when in ("new", "again"):  # into a new store, then replacing every flight
            store = Store(root)
            s = T()
            if kind == "each":
                for f in flights:
                    store_flight(store, f)
            else:
                store_flights(store, flights)
            out[f"{kind}_{when}_s"].append(T() - s)
print(json.dumps({"flights": len(flights), **out}))
"""


# the modules `run_pipeline` imports (in this process, the one that forks the workers), as JSON
_MODULES = r"""
import json, shutil, sys
from pathlib import Path
import rotequil_logs.cli.run as run_cli
jobs, folder = int(sys.argv[1]), Path(sys.argv[2])
shutil.rmtree(folder, ignore_errors=True)
run_cli.run_pipeline(Path(sys.argv[3]), store=folder / "store", out=folder / "report.html", json_out=False, jobs=jobs)
print(json.dumps(sorted(sys.modules)))
"""

# `run_pipeline` timed after importing every module the command imports (the same set for both
# job counts): what is left is the campaign's own work, its first-use costs and the workers'
_AFTER = r"""
import importlib, json, resource, shutil, sys, time
from pathlib import Path
jobs, folder = int(sys.argv[1]), Path(sys.argv[2])
for name in json.loads(Path(sys.argv[4]).read_text()):
    try:
        importlib.import_module(name)
    except Exception:
        pass
import rotequil_logs.cli.run as run_cli
shutil.rmtree(folder, ignore_errors=True)
me0 = resource.getrusage(resource.RUSAGE_SELF)
t0 = time.perf_counter()
run_cli.run_pipeline(Path(sys.argv[3]), store=folder / "store", out=folder / "report.html", json_out=False, jobs=jobs)
wall = time.perf_counter() - t0
me, ch = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
cpu = me.ru_utime + me.ru_stime - me0.ru_utime - me0.ru_stime + ch.ru_utime + ch.ru_stime
print(json.dumps({"wall_s": wall, "cpu_s": cpu}))
"""


def _env(tree: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(tree)
    env.pop("COLUMNS", None)
    return env


def _timed(cmd: list[str], env: dict[str, str], cwd: Path) -> dict[str, float]:
    """Wall seconds, CPU seconds (the process and every child it waited for) and peak RSS of one command.

    Run in ``cwd``, the tree whose package it must import: ``python -m`` puts the
    working directory first on ``sys.path``, ahead of ``PYTHONPATH``.
    """
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert proc.stderr is not None
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}): {err.decode()[-400:]}")
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "max_rss_mb": usage.ru_maxrss / 1024}


def _warm(tree: Path) -> None:
    """Byte-compile the tree once (an installed package has its bytecode)."""
    subprocess.run(
        [sys.executable, "-m", "compileall", "-q", str(tree / "rotequil_logs")], check=True, env=_env(tree)
    )


def _child_json(script: str, args: list[str], tree: Path) -> Any:
    """``python -c script *args`` in a fresh process importing ``tree``; the JSON of its last stdout line."""
    out = subprocess.run(
        [sys.executable, "-c", script, *args],
        check=True,
        capture_output=True,
        text=True,
        env=_env(tree),
        cwd=tree,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _run_command(pipeline: Path, out: Path, jobs: int) -> list[str]:
    """The whole ``rotequil-logs run`` command of ``pipeline`` into ``out`` with ``jobs`` workers."""
    return [
        sys.executable,
        "-m",
        "rotequil_logs",
        "run",
        str(pipeline),
        "--store",
        str(out / "store"),
        "--out",
        str(out / "report.html"),
        "--jobs",
        str(jobs),
    ]


def _print_jobs(runs: dict[int, list[dict[str, float]]], *, digits: int = 2, label: str = "") -> None:
    """Every wall time per job count, the best, the CPU (and peak RSS where measured), the speed-up."""
    best = {}
    for jobs in (1, 2):
        walls = ", ".join(f"{r['wall_s']:.{digits}f}" for r in runs[jobs])
        best[jobs] = min(r["wall_s"] for r in runs[jobs])
        cpu = min(r["cpu_s"] for r in runs[jobs])
        rss = (
            f"; peak RSS {max(r['max_rss_mb'] for r in runs[jobs]):.0f} MB"
            if all("max_rss_mb" in r for r in runs[jobs])
            else ""
        )
        print(
            f"  {label}--jobs {jobs}: {walls} s (best {best[jobs]:.{digits}f} s; CPU with workers "
            f"{cpu:.2f} s{rss})"
        )
    print(f"  {label}speed-up of the bests: {best[1] / best[2]:.2f}x")


def bench_run(trees: dict[str, Path], repeat: int, work: Path) -> None:
    results: dict[tuple[str, int], list[dict[str, float]]] = {}
    for i in range(repeat):
        for name, tree in trees.items():
            for jobs in (1, 2):
                cmd = _run_command(tree / "pipelines" / "demo.toml", work / f"run-{name}-{jobs}-{i}", jobs)
                results.setdefault((name, jobs), []).append(_timed(cmd, _env(tree), tree))
    print(
        f"whole `rotequil-logs run pipelines/demo.toml --store DIR --out FILE --jobs J`, {repeat} runs each:"
    )
    for name in trees:
        _print_jobs({jobs: results[(name, jobs)] for jobs in (1, 2)}, label=f"{name:>8} ")


def bench_stages(tree: Path, repeat: int, work: Path) -> None:
    print("stages of `run` in one fresh process each (s):")
    for i in range(repeat):
        for jobs in (1, 2):
            doc: dict[str, Any] = _child_json(
                _STAGES, [str(jobs), str(work / f"stages-{jobs}-{i}"), str(PIPELINE)], tree
            )
            print(f"  jobs={jobs}: " + ", ".join(f"{k[:-2]} {v:.2f}" for k, v in doc.items()))


def _paper_campaign(tree: Path, work: Path) -> Path:
    """A paper-sized simulated campaign (``simulate-campaign`` defaults: 5 β × static, rotating, 40 s
    hovers, motion capture at 100 Hz), its vehicles calibrated on its own bench data; its pipeline."""
    out = work / "paper"
    cli = [sys.executable, "-m", "rotequil_logs"]
    subprocess.run(
        [*cli, "simulate-campaign", "--out", str(out)],
        check=True,
        capture_output=True,
        env=_env(tree),
        cwd=tree,
    )
    for v in ("quad1", "quad2"):
        bench = out / "calibration" / "bench" / v
        subprocess.run(
            [
                *cli,
                "calibrate",
                str(bench / f"{v}_bench.ulg"),
                str(bench / f"{v}_psu.csv"),
                "--vehicle",
                v,
                "--out",
                str(out / "calibration" / f"{v}.json"),
            ],
            check=True,
            capture_output=True,
            env=_env(tree),
            cwd=tree,
        )
    return out / "pipelines" / "campaign.toml"


def bench_paper(tree: Path, repeat: int, work: Path) -> None:
    """The whole ``run`` command on a paper-sized campaign (20 vehicle flights), ``--jobs`` 1 and 2 alternated."""
    pipeline = _paper_campaign(tree, work)
    runs: dict[int, list[dict[str, float]]] = {1: [], 2: []}
    for i in range(repeat):
        for jobs in (1, 2):
            cmd = _run_command(pipeline, work / f"paper-run-{jobs}-{i}", jobs)
            runs[jobs].append(_timed(cmd, _env(tree), tree))
    print(
        f"whole `run` on a paper-sized campaign (simulate-campaign defaults: 10 flights, 20 vehicle flights), {repeat} runs each:"
    )
    _print_jobs(runs)


def bench_after_imports(tree: Path, repeat: int, work: Path) -> None:
    """``run_pipeline`` with ``jobs`` 1 and 2 alternated, each in a fresh process after the command's imports."""
    names: set[str] = set()
    for jobs in (1, 2):  # the parent's modules: with workers it also imports the pool's
        names.update(_child_json(_MODULES, [str(jobs), str(work / f"modules-{jobs}"), str(PIPELINE)], tree))
    listing = work / "modules.json"
    listing.write_text(json.dumps(sorted(names)))
    runs: dict[int, list[dict[str, float]]] = {1: [], 2: []}
    for i in range(repeat):
        for jobs in (1, 2):
            args = [str(jobs), str(work / f"after-{jobs}-{i}"), str(PIPELINE), str(listing)]
            runs[jobs].append(_child_json(_AFTER, args, tree))
    print(
        f"`run_pipeline` after the command's imports ({len(names)} modules imported first), "
        f"fresh process each, {repeat} runs each:"
    )
    _print_jobs(runs, digits=3)


def bench_store(tree: Path, repeat: int, work: Path) -> None:
    doc: dict[str, Any] = _child_json(_STORE, [str(repeat), str(work / "store"), str(PIPELINE)], tree)
    n = doc.pop("flights")
    print(
        f"the store alone, the campaign's {n} flights (Store.put per flight / one Store.put_many), best of {repeat}:"
    )
    for key, runs in doc.items():
        print(
            f"  {key[:-2]:>11}: {min(runs):.3f} s ({min(runs) / n * 1000:.0f} ms per flight; runs {', '.join(f'{r:.3f}' for r in runs)})"
        )


def bench_info(trees: dict[str, Path], repeat: int) -> None:
    print(f"`rotequil-logs info LOG`, {repeat} runs each (wall s / peak RSS MB):")
    rows: dict[tuple[str, str], list[dict[str, float]]] = {}
    for _ in range(repeat):
        for log in INFO_LOGS:
            for name, tree in trees.items():
                cmd = [sys.executable, "-m", "rotequil_logs", "info", str(log)]
                rows.setdefault((name, log.name), []).append(_timed(cmd, _env(tree), tree))
    for (name, log), runs in rows.items():
        walls = ", ".join(f"{r['wall_s']:.2f}" for r in runs)
        print(f"  {name:>8} {log}: {walls} s (peak RSS {max(r['max_rss_mb'] for r in runs):.0f} MB)")


def bench_commands(trees: dict[str, Path], repeat: int, work: Path) -> None:
    """``report`` from a stored campaign and ``calibrate`` of the sample bench, the trees alternated."""
    stores: dict[str, Path] = {}
    for name, tree in trees.items():  # each tree's store, written by its own run
        _timed(_run_command(tree / "pipelines" / "demo.toml", work / f"commands-{name}", 1), _env(tree), tree)
        stores[name] = work / f"commands-{name}" / "store"
    rows: dict[tuple[str, str], list[dict[str, float]]] = {}
    for i in range(repeat):
        for name, tree in trees.items():
            bench = tree / "sample_data" / "campaign" / "calibration" / "bench" / "quad1"
            cli = [sys.executable, "-m", "rotequil_logs"]
            page = str(work / f"commands-{name}-{i}.html")
            record = str(work / f"commands-{name}-{i}-cal" / "quad1.json")
            commands = {
                "report": [
                    *cli,
                    "report",
                    str(tree / "pipelines" / "demo.toml"),
                    "--store",
                    str(stores[name]),
                    "--out",
                    page,
                ],
                "calibrate": [
                    *cli,
                    "calibrate",
                    str(bench / "quad1_bench.ulg"),
                    str(bench / "quad1_psu.csv"),
                    "--vehicle",
                    "quad1",
                    "--out",
                    record,
                ],
            }
            for what, cmd in commands.items():
                rows.setdefault((name, what), []).append(_timed(cmd, _env(tree), tree))
    print(f"`report` from a stored campaign and `calibrate` of the sample bench, {repeat} runs each:")
    for (name, what), runs in rows.items():
        walls = ", ".join(f"{r['wall_s']:.2f}" for r in runs)
        best = min(r["wall_s"] for r in runs)
        peak = max(r["max_rss_mb"] for r in runs)
        print(f"  {name:>8} {what}: {walls} s (best {best:.2f} s; peak RSS {peak:.0f} MB)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline", metavar="REV", help="also time a checkout of this revision, alternated")
    ap.add_argument(
        "--only",
        default="run,after,paper,stages,store,info,commands",
        help="comma-separated: run, after, paper, stages, store, info, commands",
    )
    a = ap.parse_args()
    if not PIPELINE.is_file():
        print(f"{PIPELINE} is missing: write it with python -m rotequil_logs.sim.sample", file=sys.stderr)
        return 2
    parts = set(a.only.split(","))
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        work = Path(tmp)
        trees = {"current": REPO}
        if a.baseline:
            base = work / "baseline"
            subprocess.run(
                ["git", "-C", str(REPO), "worktree", "add", "--detach", "-q", str(base), a.baseline],
                check=True,
            )
            trees["baseline"] = base
        try:
            for tree in trees.values():
                _warm(tree)
            print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores shared: compare within one run)")
            if "run" in parts:
                bench_run(trees, a.repeat, work)
            if "stages" in parts:
                bench_stages(REPO, a.repeat, work)
            if "after" in parts:
                bench_after_imports(REPO, a.repeat, work)
            if "paper" in parts:
                bench_paper(REPO, a.repeat, work)
            if "store" in parts:
                bench_store(REPO, a.repeat, work)
            if "info" in parts:
                bench_info(trees, a.repeat)
            if "commands" in parts:
                bench_commands(trees, a.repeat, work)
            print(f"load average after: {os.getloadavg()[0]:.2f}")
        finally:
            if a.baseline:
                subprocess.run(
                    ["git", "-C", str(REPO), "worktree", "remove", "--force", str(trees["baseline"])]
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
