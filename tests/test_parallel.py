"""Parallel campaigns and ingest: worker processes and a Dask cluster give what one process gives."""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import pickle
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotequil_logs.config import load_pipeline
from rotequil_logs.errors import ConfigError
from rotequil_logs.pipeline import CampaignResult, FlightResult, IngestResult, ingest_logs, run_campaign
from tests.campaign_runs import MADE_AT, page_without_time, run_json, stored_bytes
from tests.fresh_process import run_python

ROOT = Path(__file__).resolve().parents[1]
PIPELINE = ROOT / "pipelines" / "demo.toml"
LOGS = ROOT / "sample_data" / "campaign" / "logs"


def _doc(result: CampaignResult) -> str:
    doc: dict[str, Any] = {
        "campaign": result.campaign_dict(),
        "flights": [f.to_dict() for f in result.flights],
        "errors": [e.to_dict() for e in result.errors],
    }
    return json.dumps(doc, sort_keys=True, default=str)


@pytest.fixture(scope="module")
def serial() -> CampaignResult:
    return run_campaign(load_pipeline(PIPELINE))


def test_sample_campaign_serial_is_complete(serial: CampaignResult) -> None:
    # 4 flights x 2 vehicles in the pipeline file
    assert len(serial.flights) == 8 and not serial.errors
    assert {f.vehicle for f in serial.flights} == {"quad1", "quad2"}


def test_flight_result_pickles(serial: CampaignResult) -> None:
    back = pickle.loads(pickle.dumps(serial.flights[0]))
    assert isinstance(back, FlightResult)
    assert json.dumps(back.to_dict(), default=str) == json.dumps(serial.flights[0].to_dict(), default=str)


def test_jobs_2_same_as_jobs_1(serial: CampaignResult) -> None:
    seen: list[tuple[str, int, int]] = []
    par = run_campaign(load_pipeline(PIPELINE), jobs=2, progress=lambda s, d, t: seen.append((s, d, t)))
    assert _doc(par) == _doc(serial)
    assert [d for _s, d, _t in seen] == [*range(1, 9), 8]
    assert seen[-1][0] == "campaign fits"


def test_dask_local_cluster_same_as_jobs_1(serial: CampaignResult) -> None:
    distributed: Any = importlib.import_module(
        "distributed"
    )  # the test extra installs it: fails, never skips
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        par = run_campaign(load_pipeline(PIPELINE), executor="dask", scheduler=client)
        par_addr = run_campaign(load_pipeline(PIPELINE), executor="dask", scheduler=cluster.scheduler_address)
    assert _doc(par) == _doc(serial)
    assert _doc(par_addr) == _doc(serial)


def test_bad_jobs_and_executor() -> None:
    cfg = load_pipeline(PIPELINE)
    with pytest.raises(ConfigError, match="jobs must be at least 1"):
        run_campaign(cfg, jobs=0)
    with pytest.raises(ConfigError, match="unknown executor"):
        run_campaign(cfg, executor="spark")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="cannot reach the Dask scheduler"):
        run_campaign(cfg, executor="dask", scheduler="tcp://127.0.0.1:9")


def test_ingest_jobs_2_same_as_jobs_1(tmp_path: Path) -> None:
    paths = [p for p in sorted((LOGS / "rot_b45").iterdir()) if p.suffix in (".ulg", ".bag")]
    paths.append(tmp_path / "missing.ulg")
    one = ingest_logs(paths, jobs=1)
    two = ingest_logs(paths, jobs=2)
    assert len(one.flights) >= 2 and len(one.errors) == 1

    def dump(r: IngestResult) -> str:
        return json.dumps(
            [[f.to_dict() for f in r.flights], [e.to_dict() for e in r.errors]], sort_keys=True, default=str
        )

    assert dump(one) == dump(two)


def test_ingest_command_jobs_2(tmp_path: Path) -> None:
    """``ingest --jobs 2`` stores what ``--jobs 1`` stores (the CLI, end to end)."""
    from typer.testing import CliRunner

    from rotequil_logs.cli import app

    logs = [str(p) for p in sorted((LOGS / "static_b45").iterdir()) if p.suffix in (".ulg", ".bag")]
    docs = []
    for jobs in (1, 2):
        res = CliRunner().invoke(
            app, ["ingest", *logs, "--store", str(tmp_path / f"store{jobs}"), "--jobs", str(jobs), "--json"]
        )
        assert res.exit_code == 0, res.output
        doc = json.loads(res.stdout)
        docs.append(json.dumps(doc["flights"], sort_keys=True))
        assert len(doc["flights"]) == 2 and not doc["errors"]
    assert docs[0] == docs[1]


def test_run_command_jobs_and_dask(tmp_path: Path) -> None:
    """``run --jobs 2`` and ``run --executor dask --scheduler ADDRESS`` give ``run``'s document with ``--jobs 1``."""
    import sys

    distributed: Any = importlib.import_module(
        "distributed"
    )  # the test extra installs it: fails, never skips

    def run(tag: str, *extra: str) -> dict[str, Any]:
        return run_json(PIPELINE, tmp_path, tag, *extra)

    one = run("one")
    assert len(one["flights"]) >= 4
    assert run("two", "--jobs", "2") == one
    # the same report page (but for the time it was made) and the same stored streams, byte for byte
    pages = [page_without_time(tmp_path / f"{tag}.html") for tag in ("one", "two")]
    assert len(MADE_AT.findall((tmp_path / "one.html").read_text(encoding="utf-8"))) >= 1
    assert pages[0] == pages[1]
    stored = stored_bytes(tmp_path / "one")
    assert len(stored) >= 8 * 5 and stored_bytes(tmp_path / "two") == stored
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        assert run("dask", "--executor", "dask", "--scheduler", cluster.scheduler_address) == one
    bad = subprocess.run(
        [sys.executable, "-m", "rotequil_logs", "run", str(PIPELINE), "--executor", "spark"],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        check=False,
    )
    assert bad.returncode == 2 and "choose process or dask" in bad.stderr


# ------------------------------------------------------------------ the pool and what workers send back


def test_prepared_lean_results_store_and_draw_what_whole_results_do(
    serial: CampaignResult, tmp_path: Path
) -> None:
    """Parquet encoded in workers and traces reduced there give the store files and figures of whole results."""
    from functools import partial

    from rotequil_logs.pipeline import Workers, prepare_flight, store_flight
    from rotequil_logs.report.build import report_data_from_campaign
    from rotequil_logs.report.campaign import render_report
    from rotequil_logs.store import Store

    cfg = load_pipeline(PIPELINE)
    prepare = partial(prepare_flight, store=True, display_points=1200)
    with Workers(2) as workers:
        lean = run_campaign(cfg, workers=workers, prepare=prepare, keep_logs=False)
        # the pool stays open for the next step: the report's figures built by the same workers
        lean_page = render_report(
            dataclasses.replace(report_data_from_campaign(lean, config=cfg), created_utc="T"), workers=workers
        )
    assert _doc(lean) == _doc(serial)
    # lean: no full-rate streams came back
    assert all(not f.log.streams and f.kinematics.stream is None for f in lean.flights)
    assert sum(len(f.log.streams) for f in serial.flights) > 0
    whole, prepared = Store(tmp_path / "whole"), Store(tmp_path / "prepared")
    for f in serial.flights:
        store_flight(whole, f)
    for f in lean.flights:
        store_flight(prepared, f)
    expected, got = stored_bytes(tmp_path / "whole"), stored_bytes(tmp_path / "prepared")
    assert len(expected) >= 8 * 5 and got == expected
    serial_page = render_report(
        dataclasses.replace(report_data_from_campaign(serial, config=cfg), created_utc="T")
    )
    assert lean_page == serial_page


def test_a_trace_reduced_for_display_draws_the_full_trace() -> None:
    """Trace.for_display keeps exactly what the figure draws of the full trace (peaks, gaps, time offset)."""
    from rotequil_logs.report.data import FlightView, Trace, VehicleFlight
    from rotequil_logs.report.figures import flight_timeline_figure
    from rotequil_logs.report.page import figure_data

    rng = np.random.default_rng(3)
    t = np.arange(20_000, dtype=np.float64) * 0.01
    power = 60.0 + rng.standard_normal(t.size)
    power[5_000:5_300] = np.nan  # a gap stays a gap
    power[12_345] = 400.0  # a spike
    full = {"power_w": Trace(t, power), "altitude_m": Trace(t, np.sin(t).astype(np.float64))}
    reduced = {k: v.for_display(300) for k, v in full.items()}
    assert reduced["power_w"].t_s.size < 400 and np.nanmax(reduced["power_w"].values) == 400.0
    assert reduced["power_w"].for_display(300) is reduced["power_w"]

    def figure(traces: dict[str, Trace]) -> dict[str, Any]:
        vehicles = (
            VehicleFlight(vehicle="quad1", traces=traces),  # type: ignore[arg-type]
            VehicleFlight(vehicle="quad2", traces=traces, time_offset_s=0.37),  # type: ignore[arg-type]
        )
        return figure_data(
            flight_timeline_figure(FlightView("f", "rotating", 45.0, vehicles), max_points=300)
        )

    assert figure(reduced) == figure(full)
    # drawn with another number of points, a reduced trace is reduced again, never shown raw
    other = flight_timeline_figure(
        FlightView("f", None, None, (VehicleFlight(vehicle="q", traces=reduced),)),  # type: ignore[arg-type]
        max_points=100,
    )
    assert all(len(d.x) <= 160 for d in other.data)


def test_workers_run_tasks_here_or_in_processes_and_pass_errors() -> None:

    from rotequil_logs.pipeline import Workers

    with Workers(1) as one:
        assert one.map(pow, [(2, 3), (3, 2)]) == [8, 9]
        assert one.submit(os.getpid).result() == os.getpid()
        with pytest.raises(ZeroDivisionError):
            one.submit(divmod, 1, 0).result()
    with Workers(2, preload=("json",)) as two:
        pids = set(two.map(_pid_after, [(0.2,), (0.2,), (0.2,), (0.2,)]))
        assert os.getpid() not in pids and 1 <= len(pids) <= 2
        with pytest.raises(ZeroDivisionError):
            two.submit(divmod, 1, 0).result()
    with pytest.raises(ConfigError, match="jobs must be at least 1"):
        Workers(0)


def test_a_preload_module_that_is_missing_is_left_to_the_tasks() -> None:
    """Preloading is an optimisation: a module this Python lacks does not stop the workers."""

    from rotequil_logs.pipeline import Workers

    with Workers(2, preload=("json", "rotequil_logs.no_such_module", "importlib.no_such_reader")) as two:
        assert two.map(pow, [(2, 3), (3, 2)]) == [8, 9]
    assert "json" in sys.modules and "rotequil_logs.no_such_module" not in sys.modules


def _pid_after(seconds: float) -> int:
    import time

    time.sleep(seconds)
    return os.getpid()


def test_on_result_sees_every_flight_in_the_pipeline_order() -> None:
    seen: list[tuple[int, str]] = []
    result = run_campaign(
        load_pipeline(PIPELINE), jobs=2, on_result=lambda i, f: seen.append((i, f"{f.name}/{f.vehicle}"))
    )
    assert seen == [(i, f"{f.name}/{f.vehicle}") for i, f in enumerate(result.flights)]


def test_campaign_modules_are_the_flight_modules_and_the_readers_of_its_formats() -> None:
    from rotequil_logs.pipeline import FLIGHT_MODULES, campaign_modules

    modules = campaign_modules(load_pipeline(PIPELINE))  # ULogs and ROS 1 bags
    assert modules[: len(FLIGHT_MODULES)] == FLIGHT_MODULES
    assert {"pyulog", "rosbags.rosbag1"} <= set(modules)
    assert not any(m.startswith(("pymavlink", "mcap")) for m in modules)


class _CountingWorkers:
    """A real two-process pool that notes how many flights were handed out and not finished at each hand-out."""

    def __init__(self) -> None:
        from rotequil_logs.pipeline import Workers

        self.pool = Workers(2).start()
        self.jobs = self.pool.jobs
        self.flights: list[Any] = []
        self.outstanding: list[int] = []

    def submit(self, fn: Any, *args: Any) -> Any:
        future = self.pool.submit(fn, *args)
        if getattr(fn, "__name__", "") == "_campaign_task":
            self.outstanding.append(sum(not f.done() for f in self.flights))
            self.flights.append(future)
        return future

    def close(self) -> None:
        self.pool.close()


def test_flights_are_handed_out_as_workers_free_up_and_meanwhile_runs_once(serial: CampaignResult) -> None:
    workers = _CountingWorkers()
    calls: list[int] = []
    extra: list[Any] = []
    try:
        result = run_campaign(
            load_pipeline(PIPELINE),
            jobs=2,
            workers=workers,  # type: ignore[arg-type]
            meanwhile=lambda: calls.append(len(workers.flights)),
            # a task submitted as a flight arrives is queued before the flights not yet handed out
            on_result=lambda i, f: extra.append((len(workers.flights), workers.pool.submit(abs, -i))),
        )
        extra_values = [e[1].result() for e in extra]
    finally:
        workers.close()
    assert _doc(result) == _doc(serial)
    assert len(workers.flights) == 8
    # never more than one flight queued beyond the two workers
    assert max(workers.outstanding) <= 2
    # meanwhile ran once, after the first hand-out (3 flights) and before the rest
    assert calls == [3]
    # the flights' on_result came while flights were still to be handed out
    assert extra_values == list(range(8))
    assert min(n for n, _ in extra) < 8


def test_meanwhile_is_not_called_when_flights_run_here() -> None:
    calls: list[int] = []
    run_campaign(load_pipeline(PIPELINE), jobs=1, meanwhile=lambda: calls.append(1))
    assert calls == []


def test_a_calibration_figure_built_from_the_record_file_is_the_reports_own() -> None:
    from rotequil_logs.calibration import Calibration
    from rotequil_logs.calibration.page import calibration_fit_figure
    from rotequil_logs.report.campaign import calibration_figure_data
    from rotequil_logs.report.page import figure_data

    record = load_pipeline(PIPELINE).vehicles[0].calibration
    assert record is not None
    built = calibration_figure_data(record)
    assert built == figure_data(calibration_fit_figure(Calibration.load(record)))
    assert any(t.get("name") == "plateaus (used)" for t in built["data"])


# in a fresh process: import what `run` preloads before it forks, then run a demo flight as a worker
# does (with its store encoding and display traces) and a timeline figure: which modules it adds
_FIRST_FLIGHT = """
import importlib, json, sys
from functools import partial
from rotequil_logs.config import load_pipeline
from rotequil_logs import pipeline as p
from rotequil_logs.report.data import MAX_POINTS
cfg = load_pipeline(sys.argv[2])
for name in (*p.campaign_modules(cfg), *p.PREPARE_MODULES):
    importlib.import_module(name)
before = set(sys.modules)
prepare = partial(p.prepare_flight, store=True, display_points=MAX_POINTS)
flights = [p._campaign_task(cfg, n, v, prepare, False) for n, v, _s in p.campaign_tasks(cfg)[:2]]
from rotequil_logs.report.build import flight_views
from rotequil_logs.report.campaign import flight_figure_data
flight_figure_data(flight_views(flights)[0], MAX_POINTS)
with open(sys.argv[1], "w") as fh:
    json.dump(sorted(set(sys.modules) - before), fh)
"""


def test_what_run_preloads_is_all_a_worker_imports(tmp_path: Path) -> None:
    """Each worker inherits a flight's modules from the parent instead of importing them again."""
    out = tmp_path / "new.json"
    run = run_python(_FIRST_FLIGHT, out, PIPELINE)
    assert run.returncode == 0, run.stderr
    # rosbags makes `rosbags.usertypes` as it registers a bag's message types: no module to import
    new = [m for m in json.loads(out.read_text()) if m != "rosbags.usertypes"]
    assert new == [], f"a worker's first flight imports {new}: add them to FLIGHT_MODULES / READER_MODULES"
