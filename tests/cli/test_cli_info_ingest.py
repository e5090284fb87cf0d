"""The info and ingest commands: JSON contract, stores, bad input (exit 2, no traceback)."""

from __future__ import annotations

import hashlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from rotequil_logs.store import Store

from ..ingest.known_flight import KNOWN
from ..ingest.test_ulog_contract import write_known_ulog

runner = CliRunner()


@pytest.fixture
def known(tmp_path: Path) -> Path:
    return write_known_ulog(tmp_path / "known.ulg")


def test_info_json_contract(known: Path) -> None:
    res = runner.invoke(app, ["info", str(known), "--json"])
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["format"] == "ulog"
    assert doc["duration_s"] == pytest.approx(20.0)
    names = {t["name"]: t for t in doc["topics"]}
    n = len(KNOWN.t_battery_s)
    assert names["battery_status[0]"]["count"] == n
    assert names["battery_status[0]"]["rate_hz"] == pytest.approx((n - 1) / 20.0)
    assert "battery[0].current_a" in doc["signals"]
    assert "attitude.qw" in doc["signals"]
    assert "topic" in res.stderr  # the human table goes to stderr


def test_ingest_json_contract_and_store(known: Path, tmp_path: Path) -> None:
    store = tmp_path / "store"
    res = runner.invoke(
        app,
        ["ingest", str(known), "--vehicle", "quad1", "--store", str(store), "--json", "--tag", "pilot=anna"],
    )
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    (f,) = doc["flights"]
    assert f["source"] == str(known)
    assert f["format"] == "ulog"
    assert f["vehicle"] == "quad1"
    assert f["duration_s"] == pytest.approx(20.0)
    # time-weighted (trapezoid between the samples, denser in the hover), not the plain sample mean
    t = KNOWN.t_battery_s
    truth_tw = float(np.trapezoid(KNOWN.current_a(t), t) / 20.0)
    assert abs(KNOWN.current_a(t).mean() / truth_tw - 1.0) > 0.1
    assert f["battery"]["current_mean_a"] == pytest.approx(truth_tw, rel=1e-3)
    assert f["battery"]["voltage_mean_v"] == pytest.approx(16.4 - 0.02 * 10, abs=1e-4)
    rows = Store(store).flights()
    assert len(rows) == 1
    assert rows[0]["vehicle"] == "quad1" and json.loads(rows[0]["tags"]) == {"pilot": "anna"}
    stored = Store(store).load_stream(rows[0]["flight_id"], "battery[0]")
    assert len(stored) == len(KNOWN.t_battery_s) and stored.provenance.topic == "battery_status[0]"


def test_reingest_replaces_entry(known: Path, tmp_path: Path) -> None:
    store = tmp_path / "store"
    for _ in range(2):
        res = runner.invoke(app, ["ingest", str(known), "--vehicle", "quad1", "--store", str(store)])
        assert res.exit_code == 0, res.stderr
    assert len(Store(store).flights()) == 1
    assert not [p for p in (store / "flights").iterdir() if p.name.startswith(".")]  # no temp dirs left


def test_default_store_is_dot_rotequil(known: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["ingest", str(known), "--vehicle", "q"])
    assert res.exit_code == 0, res.stderr
    assert (tmp_path / ".rotequil" / "catalog.duckdb").exists()


def _bad_inputs(tmp_path: Path, known: Path) -> dict[str, Path]:
    empty = tmp_path / "empty.ulg"
    empty.write_bytes(b"")
    rand = tmp_path / "random.ulg"
    rand.write_bytes(os.urandom(4096))
    unknown = tmp_path / "notes.xyz"
    unknown.write_bytes(b"hello, not a log at all\n" * 20)
    header_cut = tmp_path / "header_cut.ulg"
    header_cut.write_bytes(known.read_bytes()[:200])
    return {
        "empty": empty,
        "random": rand,
        "unknown": unknown,
        "header_cut": header_cut,
        "missing": tmp_path / "nope.ulg",
    }


@pytest.mark.parametrize("case", ["empty", "random", "unknown", "header_cut", "missing"])
@pytest.mark.parametrize("command", ["info", "ingest"])
def test_bad_input_exits_2_with_one_sentence(case: str, command: str, known: Path, tmp_path: Path) -> None:
    path = _bad_inputs(tmp_path, known)[case]
    before = hashlib.sha256(path.read_bytes()).hexdigest() if path.exists() else None
    args = [command, str(path), "--json"] + (["--store", str(tmp_path / "s")] if command == "ingest" else [])
    res = runner.invoke(app, args)
    assert res.exit_code == 2
    if command == "info":
        assert res.stdout == ""
    else:  # ingest always prints its document: nothing stored, the error listed
        doc = json.loads(res.stdout)
        assert doc["flights"] == []
        assert [e["source"] for e in doc["errors"]] == [str(path)]
        assert str(path) in doc["errors"][0]["error"]
    assert "Traceback" not in res.stderr
    assert str(path) in res.stderr
    assert len(res.stderr.strip().splitlines()) <= 3
    if before is not None:
        assert hashlib.sha256(path.read_bytes()).hexdigest() == before


def test_cut_ulog_reads_with_warning(known: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.ulg"
    data = known.read_bytes()
    cut.write_bytes(data[: len(data) // 2 + 7])
    res = runner.invoke(app, ["info", str(cut), "--json"])
    assert res.exit_code == 0
    doc = json.loads(res.stdout)
    assert doc["duration_s"] < 20.0
    (w,) = [w for w in doc["warnings"] if "cut" in w]
    assert "bytes" in w and "cut" in res.stderr


def test_bad_tag_is_a_user_error(known: Path, tmp_path: Path) -> None:
    res = runner.invoke(app, ["ingest", str(known), "--tag", "novalue", "--store", str(tmp_path / "s")])
    assert res.exit_code == 2 and "key=value" in res.stderr


def test_console_script_subprocess(known: Path, tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("rotequil-logs")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rotequil_logs"]
    out = subprocess.run([*cmd, "info", str(known), "--json"], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["format"] == "ulog"
    bad = subprocess.run(
        [*cmd, "info", str(tmp_path / "missing.ulg")], capture_output=True, text=True, check=False
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "no such file" in bad.stderr


def test_help_does_not_import_heavy_modules() -> None:
    code = (
        "import sys\n"
        "from rotequil_logs.cli import app\n"
        "from typer.testing import CliRunner\n"
        "r = CliRunner().invoke(app, ['--help'])\n"
        "assert r.exit_code == 0, r.output\n"
        "heavy = [m for m in ('plotly', 'pyulog', 'pymavlink', 'duckdb', 'pandas', 'scipy') if m in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_damaged_ulog_reads_up_to_the_damage_with_warning(known: Path, tmp_path: Path) -> None:
    data = bytearray(known.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 300] = bytes((i * 37 + 11) % 256 for i in range(300))
    bad = tmp_path / "damaged.ulg"
    bad.write_bytes(bytes(data))
    res = runner.invoke(app, ["info", str(bad), "--json"])
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    (w,) = [w for w in doc["warnings"] if "damaged at byte" in w]
    assert "lost" in w
    assert 0 < doc["duration_s"] < 20.0
    assert doc["streams"]["battery[0]"]["samples"] < len(KNOWN.t_battery_s)


def _window_doc(k: int) -> dict[str, object]:
    return {
        "start_s": 100.0 * k,
        "end_s": 100.0 * k + 20.0,
        "power_mean_w": 80.0 + k,
        "power_source": "current",
        "power_ci95_w": [79.0 + k, 81.0 + k],
        "n_eff": 30.0,
        "beta_mean_deg": 45.0,
        "beta_source": "circle",
        "omega_mean_rad_s": 2.4,
        "tilt_mean_deg": 1.5,
        "model_power_w": 55.0,
        "measured_over_model": 1.5,
    }


def _captured_stderr(monkeypatch: pytest.MonkeyPatch, width: int) -> io.StringIO:
    """What ``ingest``'s stderr console prints, into a StringIO (a console ``width`` columns wide)."""

    from rich.console import Console

    from rotequil_logs.cli import ingest as ingest_cli

    out = io.StringIO()
    monkeypatch.setattr(ingest_cli, "err_console", Console(file=out, width=width, highlight=False))
    return out


def test_a_long_windows_table_shows_its_ends_and_says_how_many_are_left_out(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from rotequil_logs.cli import ingest as ingest_cli

    out = _captured_stderr(monkeypatch, 200)
    flight = {
        "name": "[bold]hostile[/bold]",
        "vehicle": "quad1",
        "phases": [{"name": "hover", "start_s": 0.0, "end_s": 10.0}],
        "alignment": [{"source": "a.ulg", "offset_s": 0.0, "method": "primary", "confidence": 1.0}],
        "windows": [_window_doc(k) for k in range(100)],
    }
    ingest_cli._print_phases_and_windows([flight])
    text = out.getvalue()
    assert "0.0–20.0" in text and "9900.0–9920.0" in text  # the first and the last window
    assert "1900.0–1920.0" in text and "8000.0–8020.0" in text  # the 20th and the 20th from the end
    assert "2000.0–2020.0" not in text and "7900.0–7920.0" not in text
    assert "60 more" in text and "40 of 100 windows shown" in text
    assert "[bold]hostile[/bold]" in text  # a name is text, never markup
    out.truncate(0)
    out.seek(0)
    flight["windows"] = flight["windows"][:40]
    ingest_cli._print_phases_and_windows([flight])
    assert "3900.0–3920.0" in out.getvalue() and "more" not in out.getvalue()


def test_a_long_phase_list_shows_its_ends_and_says_how_many_are_left_out(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from rotequil_logs.cli import ingest as ingest_cli

    out = _captured_stderr(monkeypatch, 100_000)
    flight = {
        "name": "long",
        "vehicle": "quad1",
        "phases": [{"name": "hover", "start_s": 10.0 * k, "end_s": 10.0 * k + 5.0} for k in range(1000)],
        "alignment": [{"source": "a.ulg", "offset_s": 0.0, "method": "primary", "confidence": 1.0}],
        "windows": [],
    }
    ingest_cli._print_phases_and_windows([flight])
    text = out.getvalue()
    assert "hover 0.0–5.0" in text and "hover 190.0–195.0" in text  # the first 20
    assert "hover 9800.0–9805.0" in text and "hover 9990.0–9995.0" in text  # the last 20
    assert "hover 200.0–205.0" not in text and "hover 9790.0–9795.0" not in text
    assert "960 more phases" in text
    out.truncate(0)
    out.seek(0)
    flight["phases"] = flight["phases"][:40]
    ingest_cli._print_phases_and_windows([flight])
    assert "hover 390.0–395.0" in out.getvalue() and "more phases" not in out.getvalue()
