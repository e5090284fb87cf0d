"""A paper-style campaign, simulated: static and ω* flights at each β, bench data, a pipeline TOML.

:func:`write_campaign` is what ``rotequil-logs simulate-campaign`` runs and what
writes the bundled ``sample_data/``. Layout of a campaign directory::

    truth.json                          index: flights, bench tests, seeds, what was skipped
    logs/<flight>/<flight>_<vehicle>.*  vehicle logs in the chosen format, plus truth.json
    logs/<flight>/<flight>_mocap.*      motion capture of both vehicles and the payload
    calibration/bench/<vehicle>/        bench motor-test log, supply CSV, truth.json
    pipelines/campaign.toml             DESIGN.md's pipeline layout, paths relative to it
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from datetime import timedelta
from pathlib import Path
from typing import Any

from ..atomic import write_text_atomic
from ..model.params import SystemParams
from ..vocab import MODES
from .bench import simulate_bench, write_bench
from .export import export_flight, get_exporter, write_json_atomic
from .flight import DEFAULT_START_UTC, TRUTH_SCHEMA, FlightSim, default_flight_name, simulate_flight
from .powertrain import MotionCapture, default_vehicles

__all__ = ["hover_windows", "pipeline_toml", "system_dict", "write_campaign"]

#: Averaging window at the end of hover, s (the paper's final 20 s).
WINDOW_LAST_S = 20.0


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a valid TOML basic string for these contents
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    raise TypeError(f"no TOML for {value!r}")  # pragma: no cover


def pipeline_toml(
    *,
    name: str,
    system: dict[str, Any],
    vehicles: Sequence[tuple[str, str]],
    flights: Sequence[dict[str, Any]],
    last_s: float,
    report: str,
    comments: Sequence[str] = (),
) -> str:
    """A pipeline TOML in DESIGN.md's layout.

    Parameters
    ----------
    name : str
        Campaign name.
    system : dict
        The ``[system]`` table.
    vehicles : sequence of (name, calibration path)
        One ``[[vehicles]]`` entry each.
    flights : sequence of dict
        ``name``, ``mode``, ``beta_deg`` and ``logs`` (``{quad1: [...], quad2: [...], shared: [...]}``).
    last_s : float
        The averaging window at the end of hover (s).
    report : str
        ``[report] out``.
    comments : sequence of str
        Lines written as ``#`` comments at the top.

    Examples
    --------
    >>> import tomllib
    >>> text = pipeline_toml(name="c", system={"quad_mass_kg": 0.7}, vehicles=[("quad1", "q1.json")],
    ...                      flights=[{"name": "static_b30", "mode": "static", "beta_deg": 30.0,
    ...                                "logs": {"quad1": ["a.ulg"]}}], last_s=20, report="r.html")
    >>> tomllib.loads(text)["flights"][0]["logs"]["quad1"]
    ['a.ulg']
    """
    lines = [f"# {c}" for c in comments]
    lines += ["[campaign]", f"name = {_toml(name)}", "", "[system]"]
    lines += [f"{k} = {_toml(v)}" for k, v in system.items()]
    for vname, calib in vehicles:
        lines += ["", "[[vehicles]]", f"name = {_toml(vname)}", f"calibration = {_toml(calib)}"]
    for f in flights:
        lines += [
            "",
            "[[flights]]",
            f"name = {_toml(f['name'])}",
            f"mode = {_toml(f['mode'])}",
            f"beta_deg = {_toml(float(f['beta_deg']))}",
            "[flights.logs]",
        ]
        lines += [f"{k} = {_toml(list(v))}" for k, v in f["logs"].items()]
    lines += [
        "",
        "[window]",
        'phase = "hover"',
        f"last_s = {_toml(last_s)}",
        "",
        "[report]",
        f"out = {_toml(report)}",
    ]
    return "\n".join(lines) + "\n"


def system_dict(system: SystemParams | None = None) -> dict[str, Any]:
    """The ``[system]`` table of the simulated vehicles (the paper's by default)."""
    return dict((system or SystemParams()).to_dict())


def hover_windows(sim: FlightSim, vehicles: Sequence[str], last_s: float) -> dict[str, dict[str, float]]:
    """Truth of each vehicle's hover window (the last ``last_s`` seconds of hover), JSON-ready."""
    out = {}
    for name in vehicles:
        w = sim.window(name, last_s=last_s)
        out[name] = {
            "propulsion_power_w": w.propulsion_power_w,
            "electrical_power_w": w.electrical_power_w,
            "idle_power_w": w.idle_power_w,
            "model_power_w": w.model_power_w,
            "tilt_deg": w.tilt_deg,
            "tension_n": w.tension_n,
            "beta_deg": w.beta_deg,
            "omega_rad_s": w.omega_rad_s,
        }
    return out


def write_campaign(
    out: str | Path,
    betas_deg: Sequence[float],
    *,
    format: str = "ulog",
    system: SystemParams | None = None,
    duration_hover_s: float = 40.0,
    mocap: bool = True,
    mocap_rate_hz: float = 100.0,
    seed: int = 1,
    on_step: Callable[[str, int, int], None] | None = None,
) -> dict[str, Any]:
    """Simulate and write a whole campaign.

    Parameters
    ----------
    out : path-like
        Campaign directory (created).
    betas_deg : sequence of float
        Tether angles, deg; each gets a static and a rotating (ω*) flight.
    format : str
        Vehicle-log format (a key of :data:`rotequil_logs.sim.export.EXPORTERS`, or an alias
        such as ``bin``); written into ``truth.json`` by its one name.
    system : SystemParams, optional
        Masses, tether, rotors and air of the simulated system (the paper's by default);
        also the pipeline's ``[system]`` table.
    duration_hover_s : float
        Hover duration of every flight, s.
    mocap : bool
        Record motion capture (skipped, and noted, where no writer is available).
    mocap_rate_hz : float
        Motion-capture rate, Hz.
    seed : int
        Noise seed of the campaign (each flight and bench test derives its own).
    on_step : callable, optional
        Called as ``on_step(description, done, total)`` before each simulation.

    Returns
    -------
    dict
        The campaign index written to ``truth.json`` (paths relative to ``out``).
    """
    root = Path(out)
    angles = list(dict.fromkeys(float(b) for b in betas_deg))
    exporter = get_exporter(format)
    exporter.check()  # fail before simulating
    params = system or SystemParams()
    hardware = default_vehicles()
    root.mkdir(parents=True, exist_ok=True)
    flights_doc: list[dict[str, Any]] = []
    bench_doc: list[dict[str, Any]] = []
    toml_flights: list[dict[str, Any]] = []
    skipped: list[dict[str, str]] = []
    plan = [(mode, beta) for beta in angles for mode in MODES]
    total = len(plan) + len(hardware)
    step = on_step or (lambda _d, _i, _n: None)

    for k, hw in enumerate(hardware):
        step(f"bench {hw.name}", k, total)
        bench = simulate_bench(
            hw, seed=seed * 100 + k, start_utc=DEFAULT_START_UTC - timedelta(hours=2, minutes=-10 * k)
        )
        written = write_bench(bench, root / "calibration" / "bench" / hw.name)
        bench_doc.append(
            {
                "vehicle": hw.name,
                "log": written.log_path.relative_to(root).as_posix(),
                "psu_csv": written.csv_path.relative_to(root).as_posix(),
                "truth": written.truth_path.relative_to(root).as_posix(),
                "calibration": (root / "calibration" / f"{hw.name}.json").relative_to(root).as_posix(),
                "slope": hw.current_sensor.slope,
                "offset_a": hw.current_sensor.offset_a,
                "idle_power_w": hw.powertrain.idle_power_w,
                "clock_offset_s": bench.clock_offset_s,
            }
        )
    for j, (mode, beta) in enumerate(plan):
        fname = default_flight_name(mode, beta)
        step(f"flight {fname}", len(hardware) + j, total)
        sim = simulate_flight(
            mode,
            beta,
            hover_s=duration_hover_s,
            seed=seed * 1000 + j,
            system=params,
            vehicles=hardware,
            mocap=MotionCapture(rate_hz=mocap_rate_hz) if mocap else None,
            start_utc=DEFAULT_START_UTC + timedelta(minutes=10 * j),
        )
        fdir = root / "logs" / fname
        result = export_flight(sim, fdir, format=exporter.name, mocap=mocap, last_s=WINDOW_LAST_S)
        skipped += [{"flight": fname, **s} for s in result.skipped]
        by_kind: dict[str, list[str]] = {}
        for lg in result.logs:
            key = lg.vehicle if lg.kind == "vehicle" and lg.vehicle else "shared"
            by_kind.setdefault(key, []).append(Path("..", lg.path.relative_to(root)).as_posix())
        toml_flights.append({"name": fname, "mode": mode, "beta_deg": beta, "logs": by_kind})
        flights_doc.append(
            {
                "name": fname,
                "mode": mode,
                "beta_deg": beta,
                "omega_rad_s": sim.omega_rad_s,
                "dir": fdir.relative_to(root).as_posix(),
                "truth": result.truth_path.relative_to(root).as_posix(),
                "files": [lg.path.relative_to(root).as_posix() for lg in result.logs],
                "windows": hover_windows(sim, sim.vehicle_names, WINDOW_LAST_S),
            }
        )
    step("done", total, total)

    pipeline = root / "pipelines" / "campaign.toml"
    text = pipeline_toml(
        name=f"simulated campaign, beta {angles[0]:g} to {angles[-1]:g} deg (seed {seed})",
        system=system_dict(params),
        vehicles=[(hw.name, f"../calibration/{hw.name}.json") for hw in hardware],
        flights=toml_flights,
        last_s=min(WINDOW_LAST_S, duration_hover_s),
        report="../reports/campaign.html",
        comments=[
            "Written by rotequil-logs simulate-campaign; paths are relative to this file.",
            "Calibrate each vehicle first (from the campaign directory):",
            *[
                f"  rotequil-logs calibrate {b['log']} {b['psu_csv']} --vehicle {b['vehicle']} --out {b['calibration']}"
                for b in bench_doc
            ],
            "Truth: ../truth.json (index) and truth.json beside each flight's logs.",
        ],
    )
    write_text_atomic(pipeline, text)
    index = {
        "schema": TRUTH_SCHEMA.replace("sim-truth", "sim-campaign"),
        "seed": seed,
        "format": exporter.name,
        "betas_deg": angles,
        "duration_hover_s": duration_hover_s,
        "mocap_rate_hz": mocap_rate_hz if mocap else None,
        "pipeline": pipeline.relative_to(root).as_posix(),
        "flights": flights_doc,
        "bench": bench_doc,
        "skipped": skipped,
    }
    write_json_atomic(root / "truth.json", index)
    return index
