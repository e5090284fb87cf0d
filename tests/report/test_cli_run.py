"""``run``, ``report`` and ``demo`` on the bundled sample campaign: numbers, report, store, errors."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from tests.report.browser import check_report_page
from tests.report.conftest import OfflinePage

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / "pipelines" / "demo.toml"
TRUTH = REPO / "sample_data" / "campaign" / "truth.json"
FLIGHTS = ["static_b45", "rot_b45", "static_b60", "rot_b60"]

runner = CliRunner()


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any], str]:
    """``demo --out DIR --json`` once: the output folder, the JSON document, stderr."""
    out = tmp_path_factory.mktemp("demo") / "rotequil-demo"
    result = runner.invoke(app, ["demo", "--out", str(out), "--json"])
    assert result.exit_code == 0, result.stderr
    return out, json.loads(result.stdout), result.stderr


def test_demo_writes_the_report_and_a_store(demo_run: tuple[Path, dict[str, Any], str]) -> None:
    out, doc, stderr = demo_run
    assert Path(doc["report"]) == out / "report.html"
    assert (out / "report.html").stat().st_size > 1_000_000
    assert (out / "store" / "catalog.duckdb").is_file()
    assert doc["errors"] == []
    assert sorted({f["name"] for f in doc["flights"]}) == sorted(FLIGHTS)
    assert {f["vehicle"] for f in doc["flights"]} == {"quad1", "quad2"}
    assert "saving" in stderr and "η" in stderr  # the summary table and the fit


@pytest.mark.browser
def test_demo_the_readme_way_in_a_fresh_checkout(
    tmp_path: Path, open_offline: Callable[[Path], OfflinePage]
) -> None:
    # a fresh clone's data (no package inside), the console script run from its root, no options
    for folder in ("pipelines", "sample_data", "calibration"):
        shutil.copytree(
            REPO / folder, tmp_path / folder, ignore=shutil.ignore_patterns("*.html", ".rotequil")
        )
    exe = Path(sys.executable).with_name("rotequil-logs")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rotequil_logs"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([*cmd, "demo"], cwd=tmp_path, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = tmp_path / "rotequil-demo" / "report.html"
    assert proc.stdout.strip() == str(Path("rotequil-demo") / "report.html")  # the path, and only it
    assert "open" in proc.stderr and "Traceback" not in proc.stderr
    check_report_page(open_offline(report), flights=FLIGHTS, calibrations=2)
    # the bundled files were only read
    assert sorted(p.name for p in (tmp_path / "pipelines").iterdir()) == sorted(
        p.name for p in (REPO / "pipelines").iterdir() if p.name != ".rotequil"
    )


def test_campaign_numbers_agree_with_the_windows_and_the_simulator_truth(
    demo_run: tuple[Path, dict[str, Any], str],
) -> None:
    _, doc, _ = demo_run
    rows = {r["beta_deg"]: r for r in doc["campaign"]["rows"]}
    assert sorted(rows) == [45.0, 60.0]
    truth = json.loads(TRUTH.read_text(encoding="utf-8"))
    for beta, row in rows.items():
        # the row's means are the plain means of its windows (one per vehicle and flight)
        for mode in ("static", "rotating"):
            powers = [
                w["power_mean_w"]
                for f in doc["flights"]
                if f["mode"] == mode and f["beta_ref_deg"] == beta
                for w in f["windows"]
            ]
            assert len(powers) == 2
            assert row[f"{mode}_power_w"] == pytest.approx(sum(powers) / len(powers), rel=1e-12)
        assert row["saving_pct"] == pytest.approx(100 * (1 - row["rotating_power_w"] / row["static_power_w"]))
        lo, hi = row["saving_ci95_pct"]
        assert lo < row["saving_pct"] < hi
        assert 0.0 <= row["p_value"] <= 1.0
        # the model's saving at beta, from the formulas (m_q 0.7, m_p 0.6, actuator disk: P ~ T^1.5)
        g, mq, mp = 9.81, 0.7, 0.6
        b = math.radians(beta)
        t_static = math.hypot(mp * g / 2 + mq * g, mp * g / 2 * math.tan(b))
        t_rot = mp * g / 2 + mq * g
        assert row["model_saving_pct"] == pytest.approx(100 * (1 - (t_rot / t_static) ** 1.5), rel=1e-9)
        # and the measured saving is the simulator's (its true propulsion power per window) within 2 points
        true = {
            mode: [
                v["propulsion_power_w"]
                for f in truth["flights"]
                if f["mode"] == mode and f["beta_deg"] == beta
                for v in f["windows"].values()
            ]
            for mode in ("static", "rotating")
        }
        true_saving = 100 * (1 - (sum(true["rotating"]) / 2) / (sum(true["static"]) / 2))
        assert row["saving_pct"] == pytest.approx(true_saving, abs=2.0)
    # eta = model / measured over every window, near the simulator's
    eta = doc["campaign"]["eta"]
    lo, hi = doc["campaign"]["eta_ci95"]
    assert lo < eta < hi
    windows = [w for f in doc["flights"] for w in f["windows"]]
    ratios = [w["model_power_w"] / w["power_mean_w"] for w in windows]
    assert min(ratios) <= eta <= max(ratios)


def test_sample_campaign_beta_is_measured_by_motion_capture(
    demo_run: tuple[Path, dict[str, Any], str],
) -> None:
    """The sample campaign's payload is tracked by motion capture (its ROS 1 bags), so β says ``mocap``."""
    out, doc, _ = demo_run
    windows = [w for f in doc["flights"] for w in f["windows"]]
    assert len(windows) == 8 and {w["beta_source"] for w in windows} == {"mocap"}
    for f in doc["flights"]:
        (mocap,) = [s for s in f["sources"] if s["role"] == "pose"]
        assert mocap["path"].endswith("_mocap.bag") and mocap["format"] == "ros1"
    # the stored payload streams come from the bags' motion-capture topics and claim no on-board origin
    stored = sorted((out / "store" / "flights").glob("*/pose@payload.parquet"))
    assert len(stored) == 8
    for path in stored:
        prov = json.loads(pq.read_schema(path).metadata[b"rotequil.provenance"])
        assert prov["source"].endswith("_mocap.bag") and "origin" not in prov
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "(mocap)" in page and "(onboard)" not in page


@pytest.mark.browser
def test_demo_report_in_chromium_carries_the_run_numbers(
    demo_run: tuple[Path, dict[str, Any], str], open_offline: Callable[[Path], OfflinePage]
) -> None:
    out, doc, _ = demo_run
    opened = open_offline(out / "report.html")
    page = check_report_page(opened, flights=FLIGHTS, calibrations=2)
    # read back from the page's own data, compared with run --json (nothing typed in)
    assert page["campaign"] == doc["campaign"]
    from_page = {(f["name"], v["vehicle"]): v["windows"] for f in page["flights"] for v in f["vehicles"]}
    from_json = {(f["name"], f["vehicle"]): f["windows"] for f in doc["flights"]}
    assert from_page == from_json
    # and the table shows them
    text = opened.page.inner_text("#campaign-table")
    for row in doc["campaign"]["rows"]:
        assert f"{row['saving_pct']:.2f}" in text
        assert f"{row['static_power_w']:.2f}" in text


def test_report_from_the_store_gives_the_same_numbers_without_reading_logs(
    demo_run: tuple[Path, dict[str, Any], str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out, doc, _ = demo_run

    def no_logs(*args: object, **kwargs: object) -> None:
        raise AssertionError("report must not open a log")

    monkeypatch.setattr("rotequil_logs.ingest.open_log", no_logs)
    target = tmp_path / "again.html"
    result = runner.invoke(app, ["report", "--store", str(out / "store"), "--out", str(target), "--json"])
    assert result.exit_code == 0, result.stderr
    again = json.loads(result.stdout)
    assert again["report"] == str(target) and target.is_file()
    # with the pipeline as well: its flights in its order, its system, its name
    with_pipeline = runner.invoke(
        app, ["report", str(DEMO), "--store", str(out / "store"), "--out", str(tmp_path / "p.html"), "--json"]
    )
    assert with_pipeline.exit_code == 0, with_pipeline.stderr
    assert json.loads(with_pipeline.stdout)["campaign"] == doc["campaign"]
    for a, b in zip(again["campaign"]["rows"], doc["campaign"]["rows"], strict=True):
        assert a.keys() == b.keys()
        for key, value in b.items():
            exact = value is None or isinstance(value, str | int)
            assert a[key] == (value if exact else pytest.approx(value, rel=1e-9)), key
    assert again["campaign"]["eta"] == pytest.approx(doc["campaign"]["eta"], rel=1e-9)


def test_report_reads_the_catalog_through_one_connection(
    demo_run: tuple[Path, dict[str, Any], str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from rotequil_logs.report.build import flight_results_from_store
    from rotequil_logs.store import Store

    out, doc, _ = demo_run
    opened: list[bool] = []
    connect = Store._connect

    def counted(self: Store, *, read_only: bool) -> Any:
        opened.append(read_only)
        return connect(self, read_only=read_only)

    monkeypatch.setattr(Store, "_connect", counted)
    results = flight_results_from_store(Store(out / "store"))
    assert len(results) == len(doc["flights"]) == 8
    assert all(r.windows and r.phases and r.log.streams for r in results)
    # one read-only catalog connection for every flight's rows (it was about four per flight)
    assert opened == [True]


def _foreign_parquet(path: Path) -> None:  # Parquet, but no t_s column
    import pyarrow as pa

    pq.write_table(pa.table({"x": [1.0, 2.0]}), path)


def _broken_metadata(path: Path) -> None:  # this tool's columns, its provenance metadata not JSON
    table = pq.read_table(path)
    pq.write_table(table.replace_schema_metadata({b"rotequil.provenance": b"{bad"}), path)


@pytest.mark.parametrize(
    ("pattern", "damage"),
    [
        ("battery@0.parquet", b"not parquet"),
        ("battery@0.parquet", _foreign_parquet),
        ("battery@0.parquet", _broken_metadata),
        ("flight.json", b"{bad"),
        ("flight.json", b"[1, 2]"),
        ("flight.json", b"\xff\xfe"),
    ],
    ids=[
        "stream",
        "stream-foreign",
        "stream-metadata",
        "document",
        "document-not-an-object",
        "document-not-utf8",
    ],
)
def test_a_damaged_stored_file_is_one_sentence(
    demo_run: tuple[Path, dict[str, Any], str],
    tmp_path: Path,
    pattern: str,
    damage: bytes | Callable[[Path], None],
) -> None:
    out, _, _ = demo_run
    store = tmp_path / "store"
    shutil.copytree(out / "store", store)
    victim = sorted(store.glob(f"flights/*/{pattern}"))[0]
    if isinstance(damage, bytes):
        victim.write_bytes(damage)
    else:
        damage(victim)
    result = runner.invoke(
        app, ["report", str(DEMO), "--store", str(store), "--out", str(tmp_path / "r.html")]
    )
    assert result.exit_code == 2
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr
    assert str(victim) in result.stderr and "damaged" in result.stderr
    assert not (tmp_path / "r.html").exists()


def test_report_needs_a_store_that_exists(tmp_path: Path) -> None:
    result = runner.invoke(
        app, ["report", "--store", str(tmp_path / "nothing"), "--out", str(tmp_path / "r.html")]
    )
    assert result.exit_code == 2
    assert "Traceback" not in result.stderr
    assert str(tmp_path / "nothing") in result.stderr and "rotequil-logs run" in result.stderr
    neither = runner.invoke(app, ["report", "--out", str(tmp_path / "r.html")])
    assert neither.exit_code == 2 and "--store DIR" in neither.stderr and "PIPELINE.toml" in neither.stderr


# --------------------------------------------------------------------- pipeline validation via run


def _pipeline(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.toml"
    p.write_text(text, encoding="utf-8")
    return p


GOOD_HEAD = f"""
[campaign]
name = "t"

[[vehicles]]
name = "quad1"
calibration = "{REPO / "calibration" / "quad1.json"}"
"""
FLIGHT = f"""
[[flights]]
name = "f1"
mode = "static"
beta_deg = 45
[flights.logs]
quad1 = ["{REPO / "sample_data/campaign/logs/static_b45/static_b45_quad1.ulg"}"]
"""

BAD = {
    "unknown key": (GOOD_HEAD + FLIGHT + "\n[window]\nlast = 20\n", "window.last"),
    "wrong type": (GOOD_HEAD + FLIGHT.replace("beta_deg = 45", 'beta_deg = "45"'), "flights[0].beta_deg"),
    "bad mode": (GOOD_HEAD + FLIGHT.replace('"static"', '"spinning"'), "flights[0].mode"),
    "missing log": (GOOD_HEAD + FLIGHT.replace("static_b45_quad1.ulg", "nope.ulg"), "flights[0].logs.quad1"),
    "unknown vehicle": (GOOD_HEAD + FLIGHT.replace("quad1 = [", "quad3 = ["), "flights[0].logs.quad3"),
    "no flights": (GOOD_HEAD, "flights"),
    "not toml": ("[campaign\nname=", "not valid TOML"),
    "missing calibration": (
        GOOD_HEAD.replace("quad1.json", "quad9.json") + FLIGHT,
        "vehicles[0].calibration",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_each_bad_pipeline_is_one_sentence_naming_file_and_key(tmp_path: Path, case: str) -> None:
    text, key = BAD[case]
    path = _pipeline(tmp_path, text)
    result = runner.invoke(app, ["run", str(path), "--json", "--store", str(tmp_path / "s")])
    assert result.exit_code == 2, result.stderr
    assert result.stdout == ""
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert str(path) in lines[0] and key in lines[0], lines[0]
    assert lines[0].rstrip().endswith(".")
    assert not (tmp_path / "s").exists()  # nothing stored for a pipeline that does not validate


def test_a_missing_pipeline_file_is_one_sentence(tmp_path: Path) -> None:
    result = runner.invoke(app, ["run", str(tmp_path / "absent.toml")])
    assert result.exit_code == 2
    assert str(tmp_path / "absent.toml") in result.stderr and "Traceback" not in result.stderr


def test_a_failing_flight_fails_alone(tmp_path: Path) -> None:
    # one flight's log is damaged: the other is processed, reported and stored; the exit code says 2
    broken = tmp_path / "cut.ulg"
    good = REPO / "sample_data/campaign/logs/static_b45/static_b45_quad1.ulg"
    broken.write_bytes(good.read_bytes()[:40])  # the header only: nothing to read
    text = GOOD_HEAD + FLIGHT + FLIGHT.replace('"f1"', '"f2"').replace(str(good), str(broken))
    path = _pipeline(tmp_path, text)
    out = tmp_path / "r.html"
    result = runner.invoke(
        app, ["run", str(path), "--json", "--out", str(out), "--store", str(tmp_path / "s")]
    )
    assert result.exit_code == 2, result.stderr
    doc = json.loads(result.stdout)
    assert [f["name"] for f in doc["flights"]] == ["f1"]
    assert len(doc["errors"]) == 1 and str(broken) in doc["errors"][0]["source"]
    assert out.is_file() and doc["report"] == str(out)
    assert "cut.ulg" in out.read_text(encoding="utf-8")  # the failure is in the report too
