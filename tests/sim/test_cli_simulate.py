"""``simulate`` and ``simulate-campaign`` through the ``rotequil-logs`` app."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from rotequil_logs.cli.simulate import FORMATS, parse_betas
from rotequil_logs.errors import ModelDomainError
from rotequil_logs.ingest import open_log

REPO = Path(__file__).resolve().parents[2]

runner = CliRunner()


def run(*args: str) -> Any:
    return runner.invoke(app, list(args))


def test_simulate_json_and_files(tmp_path: Path) -> None:
    out = tmp_path / "flight"
    result = run(
        "simulate",
        "--mode",
        "static",
        "--beta",
        "30",
        "--duration-hover",
        "2",
        "--seed",
        "4",
        "--out",
        str(out),
        "--json",
    )
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)  # stdout holds exactly one JSON document
    assert set(doc) >= {
        "out",
        "flight",
        "mode",
        "beta_deg",
        "omega_rad_s",
        "format",
        "files",
        "truth",
        "windows",
        "skipped",
    }
    assert doc["flight"] == "static_b30" and doc["omega_rad_s"] == 0.0
    assert sorted(p.name for p in out.iterdir()) == [
        "static_b30_quad1.ulg",
        "static_b30_quad2.ulg",
        "truth.json",
    ]
    truth = json.loads((out / "truth.json").read_text())
    assert truth["generator"]["seed"] == 4
    assert doc["windows"]["quad1"]["propulsion_power_w"] == pytest.approx(
        truth["vehicles"]["quad1"]["window"]["propulsion_power_w"]
    )
    assert "static_b30_quad1.ulg" in result.stderr  # the human table


def test_simulate_one_vehicle_rotating_with_omega(tmp_path: Path) -> None:
    result = run(
        "simulate", "--mode", "rotating", "--beta", "45", "--omega", "2.0", "--vehicles", "1",
        "--duration-hover", "2", "--name", "slow", "--out", str(tmp_path), "--json",
    )  # fmt: skip
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    assert doc["omega_rad_s"] == 2.0
    assert [f["vehicle"] for f in doc["files"]] == ["quad1"]
    assert (tmp_path / "slow_quad1.ulg").is_file()


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--mode", "static", "--beta", "80"], r"tether angles in \[5, 75\] deg"),
        (["--mode", "static", "--beta", "45", "--omega", "2"], "--omega is for a rotating flight"),
        (
            ["--mode", "static", "--beta", "45", "--format", "csv"],
            "unknown output format 'csv'; choose one of ulog, dataflash, tlog",
        ),
        (
            ["--mode", "static", "--beta", "45", "--format", "crazyflie"],
            "the simulator writes no crazyflie logs",
        ),
        (["--mode", "static", "--beta", "45", "--duration-hover", "0.5"], "hover duration must be >= 1 s"),
    ],
)
def test_user_errors_are_one_sentence(tmp_path: Path, args: list[str], match: str) -> None:
    result = run("simulate", *args, "--out", str(tmp_path / "x"))
    assert result.exit_code == 2
    assert re.search(match, result.stderr), result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("command", ["simulate", "simulate-campaign"])
def test_unwritable_out_is_a_user_error(tmp_path: Path, command: str) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    args = (
        ["--mode", "static", "--beta", "45", "--duration-hover", "1"]
        if command == "simulate"
        else ["--betas", "45"]
    )
    result = run(command, *args, "--out", str(blocker / "out"))
    assert result.exit_code == 2
    assert "cannot write" in result.stderr and "choose another --out directory" in result.stderr
    assert "Traceback" not in result.stderr


#: What ``simulate --format X --mocap`` writes besides truth.json: vehicle log suffix, mocap file.
WRITTEN = {
    "ulog": (".ulg", "static_b30_mocap.bag"),
    "dataflash": (".bin", "static_b30_mocap.bag"),
    "tlog": (".tlog", "static_b30_mocap.bag"),
    "mcap": (".mcap", "static_b30_mocap.mcap"),
    "ros1": (".bag", "static_b30_mocap.bag"),
    "ros2": ("", "static_b30_mocap"),
}


@pytest.mark.parametrize("fmt", FORMATS)
def test_simulate_writes_each_format(tmp_path: Path, fmt: str) -> None:
    out = tmp_path / fmt
    result = run(
        "simulate", "--mode", "static", "--beta", "30", "--duration-hover", "1", "--format", fmt, "--mocap",
        "--seed", "2", "--out", str(out), "--json",
    )  # fmt: skip
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    suffix, mocap = WRITTEN[fmt]
    vehicle_logs = [f"static_b30_quad1{suffix}", f"static_b30_quad2{suffix}"]
    assert sorted(p.name for p in out.iterdir()) == sorted([*vehicle_logs, mocap, "truth.json"])
    assert [(Path(f["path"]).name, f["kind"], f["format"]) for f in doc["files"]] == [
        (vehicle_logs[0], "vehicle", fmt),
        (vehicle_logs[1], "vehicle", fmt),
        (mocap, "mocap", fmt if fmt in {"mcap", "ros1", "ros2"} else "ros1"),
    ]
    if fmt == "ros2":  # bag directories: metadata.yaml and the sqlite3 storage
        for name in (*vehicle_logs, mocap):
            assert sorted(p.name for p in (out / name).iterdir()) == ["metadata.yaml", f"{name}.db3"]
    truth = json.loads((out / "truth.json").read_text())
    assert truth["vehicles"]["quad1"]["format"] == fmt and truth["mocap"]["log"] == mocap
    log = open_log(out / vehicle_logs[1])
    assert log.duration_s == pytest.approx(truth["vehicles"]["quad2"]["log_duration_s"], abs=1e-5)
    assert log.stream("battery[0]")["current_a"].mean() > 0


def test_parse_betas() -> None:
    assert parse_betas("30:60:7.5") == [30.0, 37.5, 45.0, 52.5, 60.0]
    assert parse_betas("30:60:7") == [30.0, 37.0, 44.0, 51.0, 58.0]
    for bad in ("30:60", "a:b:c", "60:30:5", "30:60:0"):
        with pytest.raises(ModelDomainError, match="--betas"):
            parse_betas(bad)


def test_campaign_writes_the_tree_and_a_pipeline_that_parses(tmp_path: Path) -> None:
    out = tmp_path / "camp"
    result = run(
        "simulate-campaign", "--betas", "30:60:30", "--duration-hover", "2", "--out", str(out), "--json"
    )
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    names = ["static_b30", "rot_b30", "static_b60", "rot_b60"]
    assert [f["name"] for f in doc["flights"]] == names
    for name in names:
        d = out / "logs" / name
        assert (d / f"{name}_quad1.ulg").is_file() and (d / f"{name}_quad2.ulg").is_file()
        assert (d / "truth.json").is_file()
    for vehicle in ("quad1", "quad2"):
        b = out / "calibration" / "bench" / vehicle
        assert sorted(p.name for p in b.iterdir()) == [
            f"{vehicle}_bench.ulg",
            f"{vehicle}_psu.csv",
            "truth.json",
        ]
    pipeline = out / "pipelines" / "campaign.toml"
    cfg = tomllib.loads(pipeline.read_text())
    assert set(cfg) == {"campaign", "system", "vehicles", "flights", "window", "report"}
    assert cfg["system"]["quad_mass_kg"] == 0.7 and cfg["window"] == {"phase": "hover", "last_s": 2.0}
    assert [v["name"] for v in cfg["vehicles"]] == ["quad1", "quad2"]
    assert (pipeline.parent / cfg["vehicles"][0]["calibration"]).resolve() == (
        out / "calibration" / "quad1.json"
    ).resolve()
    assert [(f["name"], f["mode"], f["beta_deg"]) for f in cfg["flights"]] == [
        ("static_b30", "static", 30.0), ("rot_b30", "rotating", 30.0),
        ("static_b60", "static", 60.0), ("rot_b60", "rotating", 60.0),
    ]  # fmt: skip
    for f in cfg["flights"]:
        for source, paths in f["logs"].items():
            assert source in {"quad1", "quad2", "shared"}
            for p in paths:
                assert (pipeline.parent / p).exists(), p  # relative to the TOML
    index = json.loads((out / "truth.json").read_text())
    assert index["pipeline"] == "pipelines/campaign.toml"
    assert {b["vehicle"] for b in index["bench"]} == {"quad1", "quad2"}
    mocap_written = all("shared" in f["logs"] for f in cfg["flights"])
    assert mocap_written or index["skipped"], "mocap neither written nor reported as skipped"


def test_importing_the_commands_stays_light() -> None:
    code = (
        "import sys, rotequil_logs.cli.simulate\n"
        "heavy = [m for m in ('numpy', 'scipy', 'rotequil_logs.sim.flight', 'pyulog') if m in sys.modules]\n"
        "print(heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize(("alias", "name", "suffix"), [("bin", "dataflash", ".bin"), ("bag", "ros1", ".bag")])
def test_old_format_spellings_are_aliases(tmp_path: Path, alias: str, name: str, suffix: str) -> None:
    out = tmp_path / alias
    result = run(
        "simulate", "--mode", "static", "--beta", "30", "--duration-hover", "1", "--format", alias,
        "--vehicles", "1", "--out", str(out), "--json",
    )  # fmt: skip
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    assert doc["format"] == name and [f["format"] for f in doc["files"]] == [name]
    assert Path(doc["files"][0]["path"]).suffix == suffix
    assert open_log(Path(doc["files"][0]["path"])).format == name
    truth = json.loads((out / "truth.json").read_text())
    assert truth["vehicles"]["quad1"]["format"] == name
