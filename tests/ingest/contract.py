"""The contract every ingest adapter's tests subclass.

A subclass sets ``format_name`` and implements ``write_known(directory)``,
which writes :data:`KNOWN` in its format with that format's own library and
conventions and returns the path. The same facts must then hold for every
format: it is sniffed as itself, durations, battery means, ENU positions, FLU
attitude and tilt, current positive on discharge, provenance, a clear error
or warning on a cut file, and the source left unchanged.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from rotequil_logs.errors import InputFileError
from rotequil_logs.frames import tilt_deg, yaw_deg
from rotequil_logs.ingest import guess_format, open_log
from rotequil_logs.stats import time_weighted_mean
from rotequil_logs.streams import FlightLog

from .known_flight import KNOWN


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        h.update(f.read_bytes())
    return h.hexdigest()


class ReaderContract:
    """Facts that hold for every format; subclass and implement :meth:`write_known`."""

    format_name: ClassVar[str]
    #: sample times may be quantised by the format (ms in MAVLink, us in ULog)
    time_tol_s: ClassVar[float] = 2e-3
    #: formats that store float32 or scaled integers
    value_rtol: ClassVar[float] = 1e-4
    has_esc: ClassVar[bool] = False

    def write_known(self, directory: Path) -> Path:
        raise NotImplementedError

    @pytest.fixture
    def known_path(self, tmp_path: Path) -> Path:
        return self.write_known(tmp_path)

    @pytest.fixture
    def known_log(self, known_path: Path) -> FlightLog:
        return open_log(known_path)

    def test_sniffed_as_its_format(self, known_path: Path) -> None:
        assert guess_format(known_path) == self.format_name

    def test_duration(self, known_log: FlightLog) -> None:
        assert known_log.duration_s == pytest.approx(KNOWN.duration_s, abs=0.25)

    def test_battery_means_and_sign(self, known_log: FlightLog) -> None:
        bat = known_log.streams_of("battery")[0]
        t = KNOWN.t_battery_s
        assert len(bat) == len(t)
        assert np.nanmean(bat["voltage_v"]) == pytest.approx(KNOWN.voltage_v(t).mean(), rel=self.value_rtol)
        assert np.nanmean(bat["current_a"]) == pytest.approx(KNOWN.current_a(t).mean(), rel=self.value_rtol)
        # positive on discharge, and time-weighted like the truth: the battery is sampled 5x faster
        # in the hover, so a reader that lost or shifted the times fails, and the tolerance below
        # is far tighter than the gap between the plain and the time-weighted mean
        assert np.nanmin(bat["current_a"]) > 0
        truth = KNOWN.current_a(t)
        truth_tw = float(np.trapezoid(truth, t) / (t[-1] - t[0]))  # an independent formula
        plain = float(truth.mean())
        rtol = 1e-3
        assert abs(plain / truth_tw - 1.0) > 100 * rtol
        ok = np.isfinite(bat["current_a"])
        got_t, got_i = bat.t_s[ok], bat["current_a"][ok]
        assert float(np.trapezoid(got_i, got_t) / (got_t[-1] - got_t[0])) == pytest.approx(truth_tw, rel=rtol)
        assert time_weighted_mean(bat.t_s, bat["current_a"]) == pytest.approx(truth_tw, rel=rtol)

    def test_battery_times_start_at_zero(self, known_log: FlightLog) -> None:
        bat = known_log.streams_of("battery")[0]
        assert bat.t_s[0] == pytest.approx(0.0, abs=self.time_tol_s + 0.25)
        assert np.all(np.diff(bat.t_s) >= 0)

    def test_position_is_enu(self, known_log: FlightLog) -> None:
        pos = known_log.stream("local_position")
        want = KNOWN.position_enu_m(pos.t_s - pos.t_s[0])
        got = np.stack([pos["x_m"], pos["y_m"], pos["z_m"]], axis=-1)
        np.testing.assert_allclose(got, want, atol=2e-3)
        assert np.nanmax(pos["z_m"]) == pytest.approx(2.0, abs=1e-3)  # up is positive

    def test_velocity_is_enu(self, known_log: FlightLog) -> None:
        pos = known_log.stream("local_position")
        if "vz_m_s" not in pos.columns:
            pytest.skip(f"{self.format_name} writer logs no velocity")
        want = KNOWN.velocity_enu_m_s(pos.t_s - pos.t_s[0])
        got = np.stack([pos["vx_m_s"], pos["vy_m_s"], pos["vz_m_s"]], axis=-1)
        np.testing.assert_allclose(got, want, atol=2e-3)

    def test_attitude_is_flu_to_enu(self, known_log: FlightLog) -> None:
        att = known_log.stream("attitude")
        q = np.stack([att["qw"], att["qx"], att["qy"], att["qz"]], axis=-1)
        t = att.t_s - att.t_s[0]
        np.testing.assert_allclose(yaw_deg(q), KNOWN.yaw_enu_deg(t), atol=0.05)
        np.testing.assert_allclose(tilt_deg(q), KNOWN.tilt_deg(t), atol=0.05)
        np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-6)
        # the whole rotation, against quaternions built from rotation matrices (not the package's
        # frame constants): roll, pitch and yaw are all non-zero and asymmetric, so a swapped axis,
        # a sign or a conjugate fails here even where yaw and tilt agree
        want = KNOWN.q_enu_flu(t)
        got = np.where(q[:, :1] < 0, -q, q)
        np.testing.assert_allclose(got, want, atol=2e-3)
        # body left axis rises when the right wing goes down
        left_up = 2.0 * (got[:, 2] * got[:, 3] + got[:, 0] * got[:, 1])  # R[2, 1]
        roll = KNOWN.roll_deg(t)
        big = np.abs(roll) > 2.0
        assert np.all(np.sign(left_up[big]) == np.sign(roll[big]))

    def test_provenance(self, known_path: Path, known_log: FlightLog) -> None:
        bat = known_log.streams_of("battery")[0]
        assert bat.provenance.source == str(known_path)
        assert bat.provenance.sha256 == known_log.sha256
        assert bat.provenance.topic
        assert len(known_log.sha256) == 64

    def test_source_unchanged(self, known_path: Path) -> None:
        before = _digest(known_path)
        open_log(known_path)
        assert _digest(known_path) == before

    @staticmethod
    def _damaged_copy(known_path: Path, tmp_path: Path, name: str, keep: float) -> tuple[Path, Path]:
        """A copy of the log whose (largest) file keeps only the leading fraction ``keep`` of its bytes.

        Returns the copy to open and the file that was damaged (itself, for a one-file log).
        """
        if known_path.is_dir():
            copy = tmp_path / name
            shutil.copytree(known_path, copy)
            target = max(
                (p for p in copy.rglob("*") if p.is_file() and p.suffix != ".yaml"),
                key=lambda p: p.stat().st_size,
            )
        else:
            copy = target = tmp_path / f"{name}{known_path.suffix}"
            shutil.copyfile(known_path, copy)
        data = target.read_bytes()
        target.write_bytes(data[: int(len(data) * keep) + (3 if keep else 0)])
        return copy, target

    def test_cut_file_reads_with_warning_or_fails_clearly(self, known_path: Path, tmp_path: Path) -> None:
        cut, _ = self._damaged_copy(known_path, tmp_path, "cut", 0.6)
        try:
            log = open_log(cut)
        except InputFileError as err:
            assert str(cut) in str(err)  # noqa: PT017
            return
        assert log.warnings, "a cut file must say so"
        assert any("byte" in w for w in log.warnings)
        assert log.duration_s < KNOWN.duration_s

    def test_empty_file_is_a_clear_error(self, known_path: Path, tmp_path: Path) -> None:
        empty, target = self._damaged_copy(known_path, tmp_path, "empty", 0.0)
        with pytest.raises(InputFileError, match="empty") as err:
            open_log(empty)
        assert str(target) in str(err.value)

    def test_copy_has_same_sha(self, known_path: Path, tmp_path: Path, known_log: FlightLog) -> None:
        other = tmp_path / "copy" / known_path.name
        other.parent.mkdir()
        if known_path.is_dir():
            shutil.copytree(known_path, other)
        else:
            shutil.copy(known_path, other)
        assert open_log(other).sha256 == known_log.sha256
