"""Supply CSV reading: the 13 real layouts in ../shared/bench_csv, and synthetic edge cases."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.calibration import describe_column, find_plateaus, read_psu_csv
from rotequil_logs.errors import CalibrationError, InputFileError

from .synth import LEVELS, BenchData, BenchTruth, make_bench, write_psu_csv

FULL = LEVELS  # idle 0.4 A, then 1.5 / 3 / 5 / 7.5 / 10 A
TO_5A = (0.4, 1.5, 3.0, 5.0)
TO_3A = (0.4, 1.5, 3.0)
CASTLE = tuple(1.06 * x - 0.25 for x in FULL)  # ESC-side: +6 % gain, -0.25 A offset (README)

# file -> (time column, voltage column, current column, plateau levels, level tolerance A)
EXPECTED: dict[str, tuple[str, str, str, tuple[float, ...], float]] = {
    "castle_link_esc_log.csv": ("(row number)", "Voltage", "Current", CASTLE, 0.2),
    "ea_ps2000b_easypower_log.csv": ("Date + Time", "Uactual", "Iactual", FULL, 0.05),
    "eagletree_elogger_v4_fdr.csv": ("Milliseconds", "PackVolt*100", "Amps*100", FULL, 0.08),
    "junsi_powerlog6s_powerup.csv": ("interval", "voltage (cV)", "current (cA)", FULL, 0.05),
    "keysight_n6705_dlog-viewer_export.csv": (
        "Timestamp [s]",
        "N6754A in slot 1 [V]",
        "N6754A in slot 1 [A]",
        FULL,
        0.05,
    ),
    "keysight_n6705c_datalog_export.csv": ("Sample", "Volt avg 1", "Curr avg 1", FULL, 0.05),
    "korad_ka3005p_korad-logger.csv": ("Timestamp[s]", "Voltage[V]", "Current[A]", TO_5A, 0.05),
    "rigol_dp832_rof2csv.csv": ("Time", "Ch1 V", "Ch1 A", TO_3A, 0.05),
    "rigol_dp832_rogeorge_logger.csv": ("YYYY-MM-DD + HH:MM:SS", "CH1(V)", "CH1(A)", TO_3A, 0.05),
    "siglent_spd3303x_psudatalogger.csv": (
        "timestamp",
        "output1_voltage_V",
        "output1_current_A",
        TO_3A,
        0.05,
    ),
    "tyto_rcbenchmark_series1520.csv": ("Time (s)", "Voltage (V)", "Current (A)", FULL, 0.05),
    "tyto_rcbenchmark_series1580.csv": ("Time (s)", "Voltage (V)", "Current (A)", FULL, 0.05),
    "unit_udp3305s_rec2csv.csv": ("t", "voltage.1", "current.1", TO_5A, 0.05),
}

# files whose first row's absolute time is written in them
START_TIMES = {
    "ea_ps2000b_easypower_log.csv": datetime(2025, 3, 5, 14, 7, 31),
    "keysight_n6705c_datalog_export.csv": datetime(2025, 3, 5, 14, 7, 31),
    "korad_ka3005p_korad-logger.csv": datetime(2025, 3, 5, 14, 7, 31, 218000, tzinfo=UTC),
    "rigol_dp832_rogeorge_logger.csv": datetime(2025, 3, 5, 14, 7, 31),
    "siglent_spd3303x_psudatalogger.csv": datetime(2025, 3, 5, 14, 7, 31),
}


def test_every_layout_is_listed(bench_csv_dir: Path) -> None:
    assert sorted(p.name for p in bench_csv_dir.glob("*.csv")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_real_layout_columns_and_plateaus(bench_csv_dir: Path, name: str) -> None:
    time_col, volt_col, cur_col, levels, tol = EXPECTED[name]
    trace = read_psu_csv(bench_csv_dir / name)
    assert dict(trace.columns_used) == {"time": time_col, "voltage": volt_col, "current": cur_col}
    assert trace.t_s[0] == 0.0
    assert np.all(np.diff(trace.t_s) >= 0)
    assert 15.5 < float(np.nanmedian(trace.voltage_v)) < 16.1  # a 16 V supply, in volts
    assert len(trace.sha256) == 64
    found = sorted(p.mean for p in find_plateaus(trace.t_s, trace.current_a))
    # every stated level is found, and every plateau found is a stated level
    for level in levels:
        assert any(abs(m - level) <= tol for m in found), (level, found)
    for m in found:
        assert any(abs(m - level) <= tol for level in levels), (m, levels)
    # nothing above the instrument's rating
    assert max(found) < max(levels) + tol


@pytest.mark.parametrize("name", sorted(START_TIMES))
def test_real_layout_start_time(bench_csv_dir: Path, name: str) -> None:
    assert read_psu_csv(bench_csv_dir / name).start_time == START_TIMES[name]


def test_sample_interval_from_preamble(bench_csv_dir: Path) -> None:
    trace = read_psu_csv(bench_csv_dir / "keysight_n6705c_datalog_export.csv")
    assert trace.t_s[1] == pytest.approx(0.20000768, abs=1e-12)
    assert trace.t_s[-1] == pytest.approx(193 * 0.20000768, abs=1e-9)


def test_sample_time_from_comment(bench_csv_dir: Path) -> None:
    trace = read_psu_csv(bench_csv_dir / "castle_link_esc_log.csv")
    assert np.allclose(np.diff(trace.t_s), 0.5)


def test_decimal_comma_and_clock_with_centiseconds(bench_csv_dir: Path) -> None:
    trace = read_psu_csv(bench_csv_dir / "ea_ps2000b_easypower_log.csv")
    assert trace.current_a[:2].tolist() == [0.39, 0.39]
    assert trace.voltage_v[2] == 15.99
    assert trace.t_s[1] == pytest.approx(0.5)


def test_scaled_integer_units(bench_csv_dir: Path) -> None:
    trace = read_psu_csv(bench_csv_dir / "junsi_powerlog6s_powerup.csv")
    assert trace.current_a[0] == pytest.approx(0.41)
    assert trace.voltage_v[0] == pytest.approx(15.99)
    assert trace.t_s[1] == pytest.approx(0.2)


def test_other_channel(bench_csv_dir: Path) -> None:
    trace = read_psu_csv(bench_csv_dir / "rigol_dp832_rof2csv.csv", channel=3)
    assert trace.columns_used["current"] == "Ch3 A"
    assert trace.columns_used["voltage"] == "Ch3 V"
    assert float(np.mean(trace.current_a)) == pytest.approx(0.351, abs=0.002)  # the unrelated 5 V load


def test_missing_channel_fails(bench_csv_dir: Path) -> None:
    with pytest.raises(
        CalibrationError, match=r"no channel 7 for --channel; its channels are 1, 2, 3 \(columns .*'Ch1 A'"
    ):
        read_psu_csv(bench_csv_dir / "rigol_dp832_rof2csv.csv", channel=7)


@pytest.mark.parametrize("name", ["korad_ka3005p_korad-logger.csv", "tyto_rcbenchmark_series1520.csv"])
def test_channel_of_a_one_output_csv_fails(bench_csv_dir: Path, name: str) -> None:
    """--channel 2 on a one-output supply is an error, not silently channel 1 (tyto's "Servo 2" is no output)."""
    with pytest.raises(
        CalibrationError, match=r"no channel 2 for --channel; it has one output \(columns .*'Time"
    ):
        read_psu_csv(bench_csv_dir / name, channel=2)
    assert (
        read_psu_csv(bench_csv_dir / name, channel=1).columns_used
        == read_psu_csv(bench_csv_dir / name).columns_used
    )


def test_text_error_columns_are_not_candidates(bench_csv_dir: Path) -> None:
    with pytest.raises(InputFileError, match="no current column found for channel 3"):
        read_psu_csv(bench_csv_dir / "siglent_spd3303x_psudatalogger.csv", channel=3)


# ---------------------------------------------------------------- synthetic files


@pytest.fixture(scope="module")
def data() -> BenchData:
    return make_bench(BenchTruth(psu_rate_hz=2.0, seed=3))


def test_milliamps(tmp_path: Path, data: BenchData) -> None:
    trace = read_psu_csv(write_psu_csv(tmp_path / "ma.csv", data, layout="ma"))
    assert trace.columns_used == {"time": "time_s", "voltage": "voltage_mV", "current": "current_mA"}
    assert np.allclose(trace.current_a, data.psu_current_a, atol=5e-6)
    assert np.allclose(trace.voltage_v, data.psu_voltage_v, atol=5e-6)
    assert np.allclose(trace.t_s, data.psu_t_s, atol=1e-4)


def test_iso_timestamps_and_channel_columns(tmp_path: Path, data: BenchData) -> None:
    trace = read_psu_csv(write_psu_csv(tmp_path / "iso.csv", data, layout="iso"))
    assert trace.columns_used == {
        "time": "Timestamp",
        "voltage": "CH1 Voltage(V)",
        "current": "CH1 Current(A)",
    }
    assert trace.start_time == datetime(2025, 3, 5, 14, 7, 31, 250000)
    assert np.allclose(trace.t_s, data.psu_t_s, atol=2e-6)
    assert np.allclose(trace.current_a, data.psu_current_a, atol=5e-5)


def test_no_current_column_names_the_columns(tmp_path: Path, data: BenchData) -> None:
    path = write_psu_csv(tmp_path / "nocur.csv", data, layout="nocurrent")
    with pytest.raises(
        InputFileError,
        match=r"nocur\.csv: no current column found; its columns are 'Time \(s\)', 'Voltage \(V\)', "
        r"'Thrust \(gf\)', 'Mode'; name the current column with --current-col\.",
    ):
        read_psu_csv(path)


def test_overrides(tmp_path: Path) -> None:
    path = tmp_path / "odd.csv"
    path.write_text(
        "clock;bus;load_mA;note\n0;12,0;400;a\n0,5;12,0;1500;b\n1,0;11,9;3000;c\n", encoding="utf-8"
    )
    with pytest.raises(
        InputFileError, match=r"no time column found \(columns: clock, bus, load_mA, note\).*--time-col"
    ):
        read_psu_csv(path)
    partial = read_psu_csv(path, time_col="clock")  # the current is found by its unit alone
    assert partial.columns_used == {"time": "clock", "current": "load_mA"}
    assert not partial.has_voltage
    assert any("no voltage column found" in w for w in partial.warnings)
    trace = read_psu_csv(path, time_col="CLOCK", voltage_col="bus", current_col="load_mA")
    assert trace.current_a.tolist() == [0.4, 1.5, 3.0]
    assert trace.voltage_v.tolist() == [12.0, 12.0, 11.9]
    assert trace.t_s.tolist() == [0.0, 0.5, 1.0]
    listed = r"its columns are 'clock', 'bus', 'load_mA', 'note'\."
    with pytest.raises(
        CalibrationError, match=rf"odd\.csv: no column named 'amps' for --current-col; {listed}"
    ):
        read_psu_csv(path, current_col="amps")
    with pytest.raises(
        CalibrationError, match=rf"odd\.csv: no column named 'amps' for --voltage-col; {listed}"
    ):
        read_psu_csv(path, time_col="clock", voltage_col="amps")
    with pytest.raises(CalibrationError, match=rf"odd\.csv: no column named 'amps' for --time-col; {listed}"):
        read_psu_csv(path, time_col="amps")
    unnamed = tmp_path / "unnamed.csv"
    unnamed.write_text("clock,bus,load\n0,12,0.4\n1,12,1.5\n", encoding="utf-8")
    with pytest.raises(
        InputFileError, match=r"no current column found; .*'load'; name the current column with --current-col"
    ):
        read_psu_csv(unnamed, time_col="clock")
    assert read_psu_csv(unnamed, time_col="clock", current_col="load").current_a.tolist() == [0.4, 1.5]


def test_whitespace_with_nan_and_epoch(tmp_path: Path) -> None:
    path = tmp_path / "korad"
    path.write_text(
        "# Device: X\n# Timestamp[s] Voltage[V] Current[A]\n"
        "1741183651.000 16.00 0.400\n1741183651.500 16.00 NaN\n1741183652.000 15.99 1.500\n",
        encoding="utf-8",
    )
    trace = read_psu_csv(path)
    assert trace.t_s.tolist() == [0.0, 0.5, 1.0]
    assert np.isnan(trace.current_a[1])
    assert trace.start_time == datetime(2025, 3, 5, 14, 7, 31, tzinfo=UTC)
    assert any("1 of 3 current readings are missing" in w for w in trace.warnings)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "the file is empty"),
        ("just some words\nand more words\n", "no rows with numbers"),
        ("# only comments\n", "the file is empty or all comments"),
        ("voltage,current\n16,0.4\n16,1.5\n", "no time column found"),
    ],
)
def test_bad_files(tmp_path: Path, content: str, message: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(InputFileError, match=message):
        read_psu_csv(path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="no such file"):
        read_psu_csv(tmp_path / "nope.csv")


@pytest.mark.parametrize(
    ("name", "base", "unit", "scale", "channel", "current"),
    [
        ("Current (mA)", "current", "ma", 1e-3, None, True),
        ("output2_current_A", "output2_current", "a", 1.0, 2, True),
        ("Amps*100", "amps", None, 0.01, None, True),
        ("ServoCurrent*100", "servocurrent", None, 0.01, None, False),
        ("Iset", "iset", None, 1.0, None, False),
        ("Burst Current Cutoff (A)", "burst current cutoff", "a", 1.0, None, False),
        ("energy (mAh)", "energy", "mah", 1.0, None, False),
        ("current.ser", "current.ser", None, 1.0, None, False),
        ("Curr avg 3", "curr avg 3", None, 1.0, 3, True),
    ],
)
def test_describe_column(
    name: str, base: str, unit: str | None, scale: float, channel: int | None, current: bool
) -> None:
    info = describe_column(name)
    assert (info.base, info.unit, info.channel) == (base, unit, channel)
    assert info.scale == pytest.approx(scale)
    assert (info.current_score() > 0) is current
