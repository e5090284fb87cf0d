"""Parallel campaigns and ingest: worker processes and a Dask cluster give what one process gives."""

from __future__ import annotations

import importlib
import json
import pickle
from pathlib import Path
from typing import Any

import pytest

from rotequil_logs.config import load_pipeline
from rotequil_logs.errors import ConfigError
from rotequil_logs.pipeline import CampaignResult, FlightResult, IngestResult, ingest_logs, run_campaign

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
    import os
    import subprocess
    import sys

    distributed: Any = importlib.import_module(
        "distributed"
    )  # the test extra installs it: fails, never skips

    def run(tag: str, *extra: str) -> dict[str, Any]:
        args = ["run", str(PIPELINE), "--store", str(tmp_path / tag), "--out", str(tmp_path / f"{tag}.html")]
        res = subprocess.run(
            [sys.executable, "-m", "rotequil_logs", *args, "--json", *extra],
            capture_output=True,
            text=True,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            check=False,
        )
        assert res.returncode == 0, res.stderr
        doc: dict[str, Any] = json.loads(res.stdout)
        return {k: v for k, v in doc.items() if k != "report"}

    one = run("one")
    assert len(one["flights"]) >= 4
    assert run("two", "--jobs", "2") == one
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
