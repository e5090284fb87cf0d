"""Hand-built campaign data for the report tests: streams, phases and windows made here, not by the pipeline."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from rotequil_logs.calibration import Calibration, PlateauRecord
from rotequil_logs.model.params import SystemParams
from rotequil_logs.report.data import (
    BetaRow,
    CalibrationInfo,
    CampaignSummary,
    FlightView,
    ReportData,
    Trace,
    TraceKind,
    VehicleFlight,
)
from rotequil_logs.results import Alignment, Phase, SourceInfo, Window

if TYPE_CHECKING:
    from rotequil_logs.pipeline import FlightResult

HOSTILE = "<img src=x onerror=\"document.title='pwned';window.__pwned=1\">"


def _window(start: float, end: float, power: float, *, omega: float | None, beta: float) -> Window:
    return Window(
        phase="hover",
        start_s=start,
        end_s=end,
        power_source="electrical",
        power_mean_w=power,
        power_std_w=0.8,
        power_min_w=power - 2.0,
        power_max_w=power + 2.0,
        power_ci95_w=(power - 0.3, power + 0.3),
        n_eff=40.0,
        ci_method="batch means",
        electrical_power_mean_w=power + 3.0,
        voltage_mean_v=16.0,
        current_mean_a=(power + 3.0) / 16.0,
        energy_j=power * (end - start),
        covered_s=end - start,
        omega_mean_rad_s=omega,
        beta_mean_deg=beta,
        beta_source="mocap",
        tilt_mean_deg=2.0,
        model_power_w=power / 1.3,
        measured_over_model=1.3,
        warnings=("window shrunk to 18 s: the hover was short",) if omega else (),
    )


def flight(
    name: str,
    *,
    mode: str,
    beta: float,
    rate_hz: float = 100.0,
    duration_s: float = 60.0,
    power_w: float = 70.0,
) -> FlightView:
    """One flight of two vehicles: ground, takeoff, hover (window = its last 20 s), landing."""
    vehicles = []
    for vi, vname in enumerate(("quad1", "quad2")):
        t = np.arange(0.0, duration_s, 1.0 / rate_hz)
        hover = (t > 10.0) & (t < duration_s - 10.0)
        power = np.where(hover, power_w + vi, 5.0) + 0.5 * np.sin(2 * math.pi * 3.0 * t)
        power[t.size // 2] = power_w + 40.0  # one spike the display must keep
        alt = np.where(hover, 2.0, 0.0)
        omega = np.where(hover, 2.5 if mode == "rotating" else 0.0, 0.0)
        traces: dict[TraceKind, Trace] = {
            "power_w": Trace(t, power),
            "altitude_m": Trace(t, alt),
            "omega_rad_s": Trace(t, omega),
            "beta_deg": Trace(t, np.where(hover, beta, np.nan)),
            "tilt_deg": Trace(t, np.where(hover, 2.0, 0.0)),
            "voltage_v": Trace(t, 16.0 - 0.01 * t),
            "current_a": Trace(t, power / 16.0),
        }
        end = duration_s - 10.0
        phases = (
            Phase("ground", 0.0, 8.0),
            Phase("takeoff", 8.0, 10.0),
            Phase("hover", 10.0, end),
            Phase("landing", end, duration_s),
        )
        log = f"logs/{name}/{name}_{vname}.ulg"
        vehicles.append(
            VehicleFlight(
                vehicle=vname,
                traces=traces,
                phases=phases,
                windows=(
                    _window(
                        end - 20.0, end, power_w + vi, omega=2.5 if mode == "rotating" else None, beta=beta
                    ),
                ),
                alignment=(
                    Alignment(log, 0.0, "primary", 1.0),
                    Alignment(f"logs/{name}/{name}_mocap.bag", 0.25 * vi, "xcorr:altitude", 0.97),
                ),
                sources=(
                    SourceInfo(log, "ulog", f"{vi:02d}" + "ab" * 31, 0.0, "vehicle"),
                    SourceInfo(f"logs/{name}/{name}_mocap.bag", "ros1", "cd" * 32, 0.25 * vi, "pose"),
                ),
                time_offset_s=0.0,
                calibration=f"calibration/{vname}.json",
                warnings=(f"{name}_{vname}.ulg: 0.4 s of battery data lost to a dropout",),
            )
        )
    return FlightView(name=name, mode=mode, beta_ref_deg=beta, vehicles=tuple(vehicles))  # type: ignore[arg-type]


def calibration(vehicle: str) -> Calibration:
    plateaus = tuple(
        PlateauRecord(
            start_s=10.0 * i,
            end_s=10.0 * i + 8.0,
            reported_a=float(a),
            true_a=0.95 * a + 0.2 + (0.01 if i % 2 else -0.01),
            residual_a=0.01 if i % 2 else -0.01,
            idle=i == 0,
        )
        for i, a in enumerate([0.5, 2.0, 4.0, 6.0, 8.0, 10.0])
    )
    return Calibration(
        vehicle=vehicle,
        slope=0.95,
        offset_a=0.2,
        slope_ci95=(0.948, 0.952),
        offset_ci95_a=(0.19, 0.21),
        r2=0.9999,
        covariance=(1e-6, 1e-4, -1e-6),
        dof=4,
        plateaus=plateaus,
        idle_power_w=3.0,
        idle_source="lowest plateau",
        warnings=("fit uses only 6 plateaus",),
    )


def report_data(*, flight_names: tuple[str, ...] | None = None, n_pairs: int = 2, **kw: float) -> ReportData:
    """A campaign of ``n_pairs`` tether angles, each flown static and rotating."""
    betas = [45.0 + 15.0 * i if n_pairs <= 2 else 20.0 + 10.0 * i for i in range(n_pairs)]
    flights = []
    rows = []
    for i, beta in enumerate(betas):
        ps, pr = 75.0 + 5 * i, 66.0 + 2 * i
        flights.append(flight(f"static_b{beta:g}", mode="static", beta=beta, power_w=ps, **kw))
        flights.append(flight(f"rot_b{beta:g}", mode="rotating", beta=beta, power_w=pr, **kw))
        rows.append(
            BetaRow(
                beta_deg=beta,
                static_power_w=ps + 0.5,
                rotating_power_w=pr + 0.5,
                saving_pct=100.0 * (1.0 - (pr + 0.5) / (ps + 0.5)),
                saving_ci95_pct=(5.0, 15.0),
                p_value=0.001 * (i + 1),
                model_saving_pct=9.5 + 7 * i,
                static_std_w=0.9,
                rotating_std_w=1.1,
                static_ci95_w=(ps + 0.2, ps + 0.8),
                rotating_ci95_w=(pr + 0.2, pr + 0.8),
                n_static=2,
                n_rotating=2,
            )
        )
    if flight_names is not None:
        flights = [
            FlightView(name=n, mode=f.mode, beta_ref_deg=f.beta_ref_deg, vehicles=f.vehicles)
            for n, f in zip(flight_names, flights, strict=False)
        ] + flights[len(flight_names) :]
    return ReportData(
        title="hand-built campaign",
        flights=tuple(flights),
        campaign=CampaignSummary(rows=tuple(rows), eta=0.77, eta_ci95=(0.75, 0.79), drag_k=None),
        params=SystemParams(),
        calibrations=tuple(
            CalibrationInfo(f"calibration/{v}.json", "ef" * 32, calibration(v)) for v in ("quad1", "quad2")
        ),
        parameters={"window": {"phase": "hover", "last_s": 20.0}, "pipeline": "pipelines/demo.toml"},
        errors=(("logs/broken.ulg", "logs/broken.ulg: the file is cut at byte 1024; re-copy it."),),
        warnings=("one campaign warning",),
        tool_version="0.1.0",
        created_utc="2026-12-17T06:00:00+00:00",
    )


def flight_results(data: ReportData) -> list[FlightResult]:
    """The hand-built flights as pipeline results (one per vehicle and flight; an empty log)."""
    from pathlib import Path

    from rotequil_logs.calibration import identity_calibration
    from rotequil_logs.pipeline import FlightResult
    from rotequil_logs.streams import FlightLog

    out = []
    for f in data.flights:
        for v in f.vehicles:
            out.append(
                FlightResult(
                    name=f.name,
                    vehicle=v.vehicle,
                    log=FlightLog(
                        source=Path(v.sources[0].path),
                        format="ulog",
                        sha256=v.sources[0].sha256,
                        duration_s=60.0,
                    ),
                    sources=v.sources,
                    calibration=identity_calibration(v.vehicle),
                    calibration_record=None,
                    calibration_forced=False,
                    params=data.params,
                    summary={},
                    mode=f.mode,
                    beta_ref_deg=f.beta_ref_deg,
                    alignment=v.alignment,
                    phases=v.phases,
                    windows=v.windows,
                )
            )
    return out
