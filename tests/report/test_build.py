"""Report data from pipeline output: traces, the vehicles' common time axis, the campaign fits."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.pipeline import campaign_result
from rotequil_logs.report.build import campaign_summary, group_flights, traces_from_streams
from rotequil_logs.report.data import TraceKind, VehicleFlight
from rotequil_logs.results import Alignment
from rotequil_logs.streams import Provenance, Stream
from tests.report.synth import flight_results, report_data


def _stream(name: str, t: np.ndarray, **cols: np.ndarray) -> Stream:
    return Stream(
        name=name, t_s=t, columns=cols, provenance=Provenance(source="x.ulg", sha256="0" * 64, topic=name)
    )


def test_traces_are_propulsion_power_altitude_and_tilt_at_full_rate() -> None:
    t = np.linspace(0.0, 10.0, 1001)
    v = np.full(t.size, 16.0)
    i = 2.0 + np.sin(t)
    half = math.sin(math.radians(10.0) / 2)  # 10 deg about y
    q = np.ones(t.size)
    streams = {
        "battery[0]": _stream("battery[0]", t, voltage_v=v, current_a=i),
        "local_position": _stream("local_position", t, z_m=t / 5),
        "attitude": _stream(
            "attitude", t, qw=q * math.cos(math.radians(10.0) / 2), qx=0 * q, qy=q * half, qz=0 * q
        ),
    }
    traces = traces_from_streams(streams, idle_power_w=5.0)
    assert set(traces) == {"power_w", "voltage_v", "current_a", "altitude_m", "tilt_deg"}
    np.testing.assert_allclose(traces["power_w"].values, 16.0 * i - 5.0)
    assert traces["power_w"].t_s.size == 1001  # full rate: downsampling happens only when drawn
    np.testing.assert_allclose(traces["tilt_deg"].values, 10.0, atol=1e-9)
    # after the calibration stage: the true current and its propulsion power are what is drawn
    cal = {**streams, "battery[0]": _stream("battery[0]", t, voltage_v=v, current_a=i, current_true_a=0.9 * i,
                                             power_prop_w=16.0 * 0.9 * i - 3.0)}  # fmt: skip
    calibrated = traces_from_streams(cal, idle_power_w=99.0)
    np.testing.assert_allclose(calibrated["power_w"].values, 16.0 * 0.9 * i - 3.0)
    np.testing.assert_allclose(calibrated["current_a"].values, 0.9 * i)
    kin = _stream("kinematics", t, omega_rad_s=np.full(t.size, 2.9), beta_deg=np.full(t.size, 60.0))
    with_kin = traces_from_streams({**streams, "kinematics": kin}, idle_power_w=0.0)
    assert with_kin["omega_rad_s"].values[0] == 2.9 and with_kin["beta_deg"].values[0] == 60.0


def test_second_vehicle_is_shifted_through_the_source_both_share() -> None:
    # mocap t + 1.5 = quad1 t ; mocap t + 0.25 = quad2 t  =>  quad1 t = quad2 t + 1.25
    a = VehicleFlight(
        "quad1", alignment=(Alignment("q1.ulg", 0, "primary", 1), Alignment("m.bag", 1.5, "xcorr:z", 0.9))
    )
    b = VehicleFlight(
        "quad2", alignment=(Alignment("q2.ulg", 0, "primary", 1), Alignment("m.bag", 0.25, "utc", 0.9))
    )
    c = VehicleFlight("quad3", alignment=(Alignment("q3.ulg", 0, "primary", 1),))
    (view,) = group_flights([("f", "static", 45.0, a), ("f", "static", 45.0, b), ("f", "static", 45.0, c)])
    assert [v.time_offset_s for v in view.vehicles] == [0.0, 1.25, 0.0]


def test_campaign_summary_shows_the_pipeline_fits_with_spread_and_intervals() -> None:
    data = report_data()
    result = campaign_result("c", flight_results(data), params=data.params)
    summary = campaign_summary(result)
    assert summary.to_dict() == result.campaign_dict()  # the page carries run --json's numbers
    assert summary.eta == result.eta and summary.eta_ci95 == result.eta_ci95
    for row, theirs in zip(summary.rows, result.rows, strict=True):
        assert (row.beta_deg, row.static_power_w, row.rotating_power_w, row.saving_pct, row.p_value) == (
            theirs.beta_deg,
            theirs.static_power_w,
            theirs.rotating_power_w,
            theirs.saving_pct,
            theirs.p_value,
        )
        for mode in ("static", "rotating"):
            powers = [
                w.power_mean_w
                for f in data.flights
                if f.mode == mode and f.beta_ref_deg == row.beta_deg
                for v in f.vehicles
                for w in v.windows
                if w.power_mean_w is not None
            ]
            assert len(powers) == 2
            mean = float(np.mean(powers))
            assert getattr(row, f"{mode}_power_w") == pytest.approx(mean)
            # spread of all samples: each window's std is 0.8 W, the two means 1 W apart
            assert getattr(row, f"{mode}_std_w") == pytest.approx(math.sqrt(0.8**2 + 0.5**2))
            # interval of the mean: two windows 1 W apart, between-window SE 0.5 W on 1 dof, t = 12.706
            lo, hi = getattr(row, f"{mode}_ci95_w")
            assert (hi - lo) / 2 == pytest.approx(12.7062047 * 0.5, rel=1e-6)
            assert lo < mean < hi


def test_the_drawn_power_is_the_power_the_window_statistics_use() -> None:
    from rotequil_logs.pipeline import ProcessOptions, process_flight
    from rotequil_logs.report.build import vehicle_traces

    repo = Path(__file__).resolve().parents[2]
    logs = repo / "sample_data" / "campaign" / "logs" / "rot_b60"
    result = process_flight(
        [logs / "rot_b60_quad2.ulg", logs / "rot_b60_mocap.bag"],
        vehicle="quad2",
        calibration=repo / "calibration" / "quad2.json",
        options=ProcessOptions(mode="rotating", beta_ref_deg=60.0, name="rot_b60"),
    )
    traces = vehicle_traces(result)
    (window,) = result.windows
    assert window.power_mean_w is not None and window.omega_mean_rad_s is not None
    checks: list[tuple[TraceKind, float]] = [
        ("power_w", window.power_mean_w),
        ("omega_rad_s", window.omega_mean_rad_s),
    ]
    for kind, expected in checks:
        tr = traces[kind]
        inside = (tr.t_s >= window.start_s) & (tr.t_s <= window.end_s)
        # a plain sample mean against the window's time-weighted one: the same signal, so within 0.5 %
        assert float(np.nanmean(tr.values[inside])) == pytest.approx(expected, rel=5e-3), kind


def test_a_flight_with_thrust_but_no_current_shows_the_power_of_its_thrust() -> None:
    t = np.linspace(0.0, 5.0, 501)
    thrust = np.full(t.size, 9.81)
    traces = traces_from_streams({"thrust": _stream("thrust", t, thrust_n=thrust)}, idle_power_w=0.0)
    # P = T^1.5 / (r_p sqrt(2 pi rho N_p)) with the paper's rotors: r 0.1 m, rho 1.225, N 4
    expected = 9.81**1.5 / (0.1 * math.sqrt(2 * math.pi * 1.225 * 4))
    np.testing.assert_allclose(traces["power_w"].values, expected)
