"""``rotequil-logs calibrate``: end to end from a PX4 ULog and a supply CSV, JSON contract, bad input."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rotequil_logs.calibration import Calibration
from rotequil_logs.cli import app

from ..conftest import OpenedPage
from .synth import BenchTruth, make_bench, write_bench_ulog, write_psu_csv

REPO = Path(__file__).resolve().parents[2]
README_PART = Path(__file__).resolve().parents[2] / "README.md"
CONTRACT = {"vehicle", "slope", "offset_a", "slope_ci95", "offset_ci95_a", "r2", "idle_power_w", "clock_offset_s",
            "n_plateaus"}  # fmt: skip

runner = CliRunner()


@pytest.fixture(autouse=True)
def _calibrate_is_registered() -> None:
    names = {c.name for c in app.registered_commands}
    if "calibrate" not in names:
        pytest.fail(
            "rotequil_logs.cli does not register the calibrate command (rotequil_logs.cli.calibrate.calibrate)"
        )


@pytest.fixture(scope="module")
def truth() -> BenchTruth:
    return BenchTruth(slope=0.96, offset_a=0.15, clock_offset_s=5.6, psu_rate_hz=2.0, seed=21)


@pytest.fixture
def bench(tmp_path: Path, truth: BenchTruth) -> tuple[Path, Path, BenchTruth]:
    data = make_bench(truth)
    log = write_bench_ulog(tmp_path / "bench.ulg", data, armed_from_s=truth.edges_s[0] - 0.5)
    csv = write_psu_csv(tmp_path / "psu.csv", data)
    return log, csv, data.truth


def test_end_to_end_ulog(
    bench: tuple[Path, Path, BenchTruth], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    log, csv, truth = bench
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["calibrate", "bench.ulg", "psu.csv", "--vehicle", "quad1", "--json"])
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert set(doc) == CONTRACT | {"warnings", "failed_checks", "vehicle_ids", "record", "report"}
    assert doc["failed_checks"] == []
    assert doc["vehicle_ids"] == []  # the synthetic bench log names no vehicle (no sys_uuid, no MAV_SYS_ID)
    assert doc["vehicle"] == "quad1"
    assert doc["slope"] == pytest.approx(truth.slope, rel=0.003)
    assert doc["offset_a"] == pytest.approx(truth.offset_a, abs=0.02)
    assert doc["slope_ci95"][0] < doc["slope"] < doc["slope_ci95"][1]
    # the first idle plateau is disarmed; motors stopped there
    assert doc["idle_power_w"] == pytest.approx(truth.idle_power_w, rel=0.015)
    assert doc["clock_offset_s"] == pytest.approx(truth.clock_offset_s, abs=0.06)
    assert doc["n_plateaus"] == 7
    assert doc["warnings"] == []
    assert doc["record"] == os.path.join("calibration", "quad1.json")
    assert doc["report"] == os.path.join("calibration", "quad1.html")
    cal = Calibration.load(tmp_path / "calibration" / "quad1.json")
    assert cal.slope == doc["slope"] and cal.idle_power_w == doc["idle_power_w"]
    assert cal.reported_signal == "battery[0].current_a"
    assert "while disarmed" in cal.idle_source
    hashes = {s.role: s.sha256 for s in cal.sources}
    assert hashes == {
        "bench_log": hashlib.sha256(log.read_bytes()).hexdigest(),
        "psu_csv": hashlib.sha256(csv.read_bytes()).hexdigest(),
    }
    page = (tmp_path / "calibration" / "quad1.html").read_text(encoding="utf-8")
    external = re.findall(r"<script[^>]*\bsrc=", page)
    assert external == []  # no CDN: plotly.js is embedded
    assert "Plotly.newPlot" in page and len(page) > 1_000_000
    assert "calibration-figure" in page and "quad1" in page
    assert "slope" in res.stderr and "plateaus" in res.stderr  # the human tables on stderr
    assert not list((tmp_path / "calibration").glob(".*.tmp"))


def test_explicit_outputs_and_forced_offset(bench: tuple[Path, Path, BenchTruth], tmp_path: Path) -> None:
    log, csv, truth = bench
    out, page = tmp_path / "r" / "q.json", tmp_path / "p" / "q.html"
    args = ["calibrate", str(log), str(csv), "--vehicle", "q1", "--out", str(out), "--report", str(page)]
    res = runner.invoke(app, [*args, "--clock-offset", f"{truth.clock_offset_s:.3f}", "--json"])
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["clock_offset_s"] == float(f"{truth.clock_offset_s:.3f}")
    assert Calibration.load(out).clock_offset_method == "forced"
    assert page.exists() and doc["report"] == str(page)
    human = runner.invoke(app, [*args, "--force"])  # without --json nothing goes to stdout
    assert human.exit_code == 0 and human.stdout == ""


def test_firmware_filter_warning_from_ulog_parameters(tmp_path: Path, truth: BenchTruth) -> None:
    data = make_bench(truth)
    log = write_bench_ulog(tmp_path / "f.ulg", data, parameters={"BAT1_I_FILT": 0.25})
    csv = write_psu_csv(tmp_path / "psu.csv", data, layout="ma")
    res = runner.invoke(
        app, ["calibrate", str(log), str(csv), "--vehicle", "q", "--out", str(tmp_path / "q.json"), "--json"]
    )
    assert res.exit_code == 0, res.stderr
    (w,) = json.loads(res.stdout)["warnings"]
    assert "BAT1_I_FILT = 0.25" in w
    assert "BAT1_I_FILT" in res.stderr


def test_esc_csv_as_bench_log(bench_csv_dir: Path, tmp_path: Path) -> None:
    res = runner.invoke(
        app,
        ["calibrate", str(bench_csv_dir / "castle_link_esc_log.csv"), str(bench_csv_dir / "tyto_rcbenchmark_series1580.csv"),
         "--vehicle", "castle", "--out", str(tmp_path / "c.json"), "--json"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["slope"] == pytest.approx(1 / 1.06, abs=0.03)
    assert doc["n_plateaus"] >= 6


def test_csv_without_current_exits_2(
    bench: tuple[Path, Path, BenchTruth], tmp_path: Path, truth: BenchTruth
) -> None:
    log, _, _ = bench
    bad = write_psu_csv(tmp_path / "nocur.csv", make_bench(truth), layout="nocurrent")
    res = runner.invoke(
        app, ["calibrate", str(log), str(bad), "--vehicle", "q", "--out", str(tmp_path / "q.json")]
    )
    assert res.exit_code == 2
    assert (
        "no current column found" in res.stderr
        and "'Thrust (gf)'" in res.stderr
        and "--current-col" in res.stderr
    )
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert not (tmp_path / "q.json").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["missing.ulg", "psu.csv", "--vehicle", "q"], "no such file"),
        (["bench.ulg", "missing.csv", "--vehicle", "q"], "no such file"),
        (["bench.ulg", "psu.csv", "--vehicle", "../q"], "not usable as a file name"),
        (["bench.ulg", "psu.csv", "--vehicle", "q", "--current-col", "Amps"], "no column named 'Amps'"),
        (["psu.csv", "psu.csv", "--vehicle", "q", "--clock-offset", "400"], "found only 0 steady plateaus"),
    ],
)
def test_user_errors_exit_2(
    bench: tuple[Path, Path, BenchTruth],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    args: list[str],
    message: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["calibrate", *args])
    assert res.exit_code == 2, res.output
    assert message in res.stderr
    assert "Traceback" not in res.stderr


def test_subprocess_bad_csv_has_no_traceback(bench: tuple[Path, Path, BenchTruth], tmp_path: Path) -> None:
    log, _, _ = bench
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\nx,y\n", encoding="utf-8")
    out = subprocess.run(
        [sys.executable, "-m", "rotequil_logs", "calibrate", str(log), str(bad), "--vehicle", "q"],
        capture_output=True, text=True, cwd=tmp_path, check=False,
    )  # fmt: skip
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and "bad.csv" in out.stderr
    assert out.stdout == ""


def test_readme_section_commands_run(tmp_path: Path) -> None:
    """Every command in the README's Calibrate section runs, writing only to a scratch directory.

    The bundled records (copied here as ``calibration/``) are never touched: the tour writes where
    its ``--out`` says, and a second run over the same record needs ``--force``.
    """
    readme = README_PART.read_text(encoding="utf-8")
    start = readme.index("### Calibrate the current sensor")
    text = readme[start : readme.index("\n### ", start + 1)]
    blocks = re.findall(r"```(bash|python|console)\n(.*?)```", text, flags=re.S)
    shutil.copytree(REPO / "calibration", tmp_path / "calibration", ignore=shutil.ignore_patterns("*.html"))
    bundled = {p.name: p.read_bytes() for p in (tmp_path / "calibration").iterdir()}
    ran, outs = 0, []
    for kind, body in blocks:
        if kind == "python":
            done = subprocess.run(
                [sys.executable, "-c", body], cwd=tmp_path, capture_output=True, text=True, check=False
            )
            assert done.returncode == 0, done.stderr
            ran += 1
            continue
        for line in body.strip().splitlines():
            argv = shlex.split(line.removeprefix("$ "))
            assert argv[0] == "rotequil-logs", line
            assert "--out" in argv, f"the tour must name a scratch record with --out: {line}"
            outs.append(Path(argv[argv.index("--out") + 1]))
            cwd = Path.cwd()
            os.chdir(tmp_path)
            try:
                res = runner.invoke(app, argv[1:])
            finally:
                os.chdir(cwd)
            assert res.exit_code == 0, f"{line}\n{res.stderr}"
            ran += 1
    assert ran == 3
    assert {p.name: p.read_bytes() for p in (tmp_path / "calibration").iterdir()} == bundled
    for out in outs:
        assert out.parts[0] != "calibration", out
        cal = Calibration.load(tmp_path / out)
        assert cal.slope == pytest.approx(0.95, rel=0.003) and cal.offset_a == pytest.approx(0.2, abs=0.02)
        assert (tmp_path / out).with_suffix(".html").exists()


@pytest.mark.browser
def test_page_renders_in_chromium(
    bench: tuple[Path, Path, BenchTruth], tmp_path: Path, open_in_chromium: Callable[[Path], OpenedPage]
) -> None:
    log, csv, _ = bench
    page_path = tmp_path / "page.html"
    res = runner.invoke(
        app,
        [
            "calibrate",
            str(log),
            str(csv),
            "--vehicle",
            "q",
            "--out",
            str(tmp_path / "q.json"),
            "--report",
            str(page_path),
        ],
    )
    assert res.exit_code == 0, res.stderr
    opened = open_in_chromium(page_path)
    opened.page.wait_for_selector("#calibration-figure .main-svg", timeout=15_000)
    n_traces = opened.page.evaluate("document.getElementById('calibration-figure').data.length")
    assert opened.errors == []
    assert n_traces >= 5  # two currents, plateau means, fit line, band, residuals
