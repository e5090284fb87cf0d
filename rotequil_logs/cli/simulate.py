"""``rotequil-logs simulate`` and ``simulate-campaign``: realistic synthetic flights with known truth.

Heavy modules (numpy, scipy, the simulator, the writers) are imported inside the commands so
that ``rotequil-logs --help`` stays light.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, get_args

import typer

from ..errors import ModelDomainError
from ._common import emit_json, err_console, user_errors

if TYPE_CHECKING:  # pragma: no cover
    from ..sim.export import ExportResult
    from ..sim.flight import FlightSim

__all__ = ["FORMATS", "parse_betas", "simulate", "simulate_campaign"]

#: Output formats, as ``--format`` takes them (the keys of :data:`rotequil_logs.sim.export.EXPORTERS`).
OutputFormat = Literal["ulog", "bin", "tlog", "mcap", "bag", "ros2"]
FORMATS: tuple[str, ...] = get_args(OutputFormat)
#: Flight modes.
FlightMode = Literal["static", "rotating"]
#: Vehicles of the simulated system, in order.
_VEHICLES = ("quad1", "quad2")


def parse_betas(text: str) -> list[float]:
    """Parse ``START:STOP:STEP`` (deg) into angles from START up to STOP, STOP included when a step lands on it.

    A single number is one angle.

    Raises
    ------
    ModelDomainError
        For text that is not START:STOP:STEP with a positive STEP and STOP >= START.

    Examples
    --------
    >>> parse_betas("30:60:7.5")
    [30.0, 37.5, 45.0, 52.5, 60.0]
    >>> parse_betas("45")
    [45.0]
    """
    parts = text.split(":")
    try:
        if len(parts) == 1:
            return [float(parts[0])]
        if len(parts) != 3:
            raise ValueError(text)
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise ModelDomainError(
            f"--betas must be START:STOP:STEP in degrees (e.g. 30:60:7.5) or one angle; got {text!r}"
        ) from None
    if not all(math.isfinite(x) for x in (start, stop, step)) or step <= 0.0:
        raise ModelDomainError(f"--betas STEP must be a positive number of degrees; got {text!r}")
    if stop < start:
        raise ModelDomainError(f"--betas STOP must not be below START; got {text!r}")
    count = math.floor((stop - start) / step + 1e-9)
    if count >= 50:
        raise ModelDomainError(f"--betas {text!r} gives {count + 1} angles; a campaign takes at most 50")
    return [round(start + i * step, 9) for i in range(count + 1)]


def _files(result: ExportResult) -> list[dict[str, Any]]:
    return [
        {"path": str(lg.path), "kind": lg.kind, "vehicle": lg.vehicle, "format": lg.format}
        for lg in result.logs
    ]


def _windows(sim: FlightSim, vehicles: Sequence[str], last_s: float) -> dict[str, dict[str, float]]:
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


def _print_flight(sim: FlightSim, result: ExportResult, vehicles: Sequence[str], last_s: float) -> None:
    from rich import box
    from rich.table import Table

    title = (
        f"{sim.name}: {sim.mode}, β {sim.beta_deg:g}°, ω_C {sim.omega_rad_s:.3f} rad/s, "
        f"hover {sim.plan.hover_s:g} s (truth: window = last {min(last_s, sim.plan.hover_s):g} s of hover)"
    )
    table = Table(
        title=title,
        title_justify="left",
        caption="window means; P_prop = P_elec − P_idle (what calibrated V·I minus idle should give)",
        caption_justify="left",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
    )
    logs = {lg.vehicle: lg for lg in result.logs if lg.kind == "vehicle"}
    rows = []
    for name in vehicles:
        w = sim.window(name, last_s=last_s)
        rows.append(
            [
                name,
                logs[name].path.name if name in logs else "-",
                f"{w.propulsion_power_w:.1f}",
                f"{w.electrical_power_w:.1f}",
                f"{w.idle_power_w:.1f}",
                f"{w.model_power_w:.1f}",
                f"{w.tilt_deg:.2f}",
                f"{w.tension_n:.2f}",
            ]
        )
    headers = ("vehicle", "log", "P_prop\nW", "P_elec\nW", "P_idle\nW", "model\nW", "tilt\n°", "F\nN")
    for j, header in enumerate(headers):
        # never truncate: a too-narrow terminal gets a wider line instead
        width = max([len(x) for x in header.splitlines()] + [len(r[j]) for r in rows])
        table.add_column(header, justify="left" if j < 2 else "right", no_wrap=True, min_width=width)
    for r in rows:
        table.add_row(*r)
    err_console.print(table)
    for lg in result.logs:
        if lg.kind == "mocap":
            err_console.print(f"motion capture: {lg.path}", markup=False)
    for s in result.skipped:
        err_console.print(f"skipped {s['what']}: {s['reason']}", markup=False)
    err_console.print(f"truth: {result.truth_path}", markup=False)


_FORMAT_HELP = "Output format: " + ", ".join(FORMATS) + "."


@user_errors
def simulate(
    mode: Annotated[
        FlightMode, typer.Option("--mode", help="static formation, or rotating at ω* (or --omega).")
    ],
    beta: Annotated[float, typer.Option("--beta", metavar="DEG", help="Tether angle from vertical (deg).")],
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Output directory (created if missing).")],
    duration_hover: Annotated[
        float, typer.Option("--duration-hover", metavar="S", help="Hover duration (s); the paper's is 40.")
    ] = 40.0,
    format: Annotated[OutputFormat, typer.Option("--format", help=_FORMAT_HELP)] = "ulog",
    vehicles: Annotated[
        int,
        typer.Option(
            "--vehicles", min=1, max=2, help="How many vehicles' logs to write (quad1, then quad2)."
        ),
    ] = 2,
    mocap: Annotated[
        bool,
        typer.Option(
            "--mocap", help="Also write a motion-capture recording of both vehicles and the payload."
        ),
    ] = False,
    seed: Annotated[int, typer.Option("--seed", metavar="N", help="Noise seed.")] = 1,
    omega: Annotated[
        float | None,
        typer.Option(
            "--omega", metavar="RAD_S", help="Formation rate of a rotating flight instead of ω* (rad/s)."
        ),
    ] = None,
    name: Annotated[
        str | None,
        typer.Option("--name", metavar="NAME", help="Flight name and file stem [static_b45, rot_b45]."),
    ] = None,
    json_out: Annotated[
        bool,
        typer.Option(
            "--json", help="Write one JSON document {out, flight, files, truth, windows} to stdout."
        ),
    ] = False,
) -> None:
    """Simulate one flight of the two-quadrotor tethered-payload system and write its logs plus truth.json."""
    from ..sim.export import check_mocap, export_flight, get_exporter
    from ..sim.flight import simulate_flight
    from ..sim.powertrain import MotionCapture

    if mode == "static" and omega is not None:
        raise ModelDomainError("--omega is for a rotating flight; drop it or pass --mode rotating")
    get_exporter(format).check()  # fail before simulating
    if mocap:
        check_mocap(format)
    with err_console.status("simulating", spinner="dots"):
        sim = simulate_flight(
            mode,
            beta,
            omega_rad_s=omega,
            hover_s=duration_hover,
            seed=seed,
            name=name,
            mocap=MotionCapture() if mocap else None,
        )
        names = list(_VEHICLES[:vehicles])
        with _writing(out):
            result = export_flight(sim, out, format=format, vehicles=names, mocap=mocap, mocap_required=mocap)
    last_s = 20.0
    _print_flight(sim, result, names, last_s)
    if json_out:
        emit_json(
            {
                "out": str(out),
                "flight": sim.name,
                "mode": sim.mode,
                "beta_deg": sim.beta_deg,
                "omega_rad_s": sim.omega_rad_s,
                "format": format,
                "seed": seed,
                "files": _files(result),
                "truth": str(result.truth_path),
                "windows": _windows(sim, names, last_s),
                "skipped": list(result.skipped),
                "cpu_s": sim.cpu_s,
            }
        )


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


@user_errors
def simulate_campaign(
    out: Annotated[
        Path,
        typer.Option("--out", metavar="DIR", help="Output directory of the campaign (created if missing)."),
    ],
    betas: Annotated[
        str,
        typer.Option(
            "--betas",
            metavar="START:STOP:STEP",
            help="Tether angles (deg) from START to STOP in steps of STEP, STOP included when a step lands on it.",
        ),
    ] = "30:60:7.5",
    format: Annotated[OutputFormat, typer.Option("--format", help=_FORMAT_HELP)] = "ulog",
    duration_hover: Annotated[
        float, typer.Option("--duration-hover", metavar="S", help="Hover duration of every flight (s).")
    ] = 40.0,
    mocap: Annotated[
        bool,
        typer.Option(
            "--mocap/--no-mocap",
            help="Record motion capture of every flight (skipped with a note without a writer).",
        ),
    ] = True,
    seed: Annotated[int, typer.Option("--seed", metavar="N", help="Noise seed of the campaign.")] = 1,
    json_out: Annotated[
        bool,
        typer.Option("--json", help="Write one JSON document {out, flights, bench, pipeline} to stdout."),
    ] = False,
) -> None:
    """Simulate a paper-style campaign: static and ω* flights at each β, bench calibration data, a pipeline TOML."""
    from datetime import timedelta

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from ..sim.bench import simulate_bench, write_bench
    from ..sim.export import export_flight, get_exporter, write_json_atomic
    from ..sim.flight import DEFAULT_START_UTC, TRUTH_SCHEMA, default_flight_name, simulate_flight
    from ..sim.powertrain import MotionCapture, default_vehicles

    angles = list(dict.fromkeys(parse_betas(betas)))
    get_exporter(format).check()  # fail before simulating
    hardware = default_vehicles()
    root = out
    with _writing(out):
        root.mkdir(parents=True, exist_ok=True)
    last_s = 20.0
    flights_doc: list[dict[str, Any]] = []
    bench_doc: list[dict[str, Any]] = []
    toml_flights: list[dict[str, Any]] = []
    skipped: list[dict[str, str]] = []
    plan = [(mode, beta) for beta in angles for mode in ("static", "rotating")]
    with (
        _writing(out),
        Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total}"),
            TimeElapsedColumn(),
            console=err_console,
            transient=True,
        ) as progress,
    ):
        task = progress.add_task("bench", total=len(plan) + len(hardware))
        for k, hw in enumerate(hardware):
            progress.update(task, description=f"bench {hw.name}")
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
            progress.advance(task)
        for j, (mode, beta) in enumerate(plan):
            fname = default_flight_name("rotating" if mode == "rotating" else "static", beta)
            progress.update(task, description=f"flight {fname}")
            sim = simulate_flight(
                mode,
                beta,
                hover_s=duration_hover,
                seed=seed * 1000 + j,
                vehicles=hardware,
                mocap=MotionCapture() if mocap else None,
                start_utc=DEFAULT_START_UTC + timedelta(minutes=10 * j),
            )
            fdir = root / "logs" / fname
            result = export_flight(sim, fdir, format=format, mocap=mocap, last_s=last_s)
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
                    "windows": _windows(sim, sim.vehicle_names, last_s),
                }
            )
            progress.advance(task)

    pipeline = root / "pipelines" / "campaign.toml"
    text = pipeline_toml(
        name=f"simulated campaign, beta {angles[0]:g} to {angles[-1]:g} deg (seed {seed})",
        system=simulate_system_dict(),
        vehicles=[(hw.name, f"../calibration/{hw.name}.json") for hw in hardware],
        flights=toml_flights,
        last_s=min(last_s, duration_hover),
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
    with _writing(out):
        pipeline.parent.mkdir(parents=True, exist_ok=True)
        _write_text_atomic(pipeline, text)
    index = {
        "schema": TRUTH_SCHEMA.replace("sim-truth", "sim-campaign"),
        "seed": seed,
        "format": format,
        "betas_deg": angles,
        "duration_hover_s": duration_hover,
        "pipeline": pipeline.relative_to(root).as_posix(),
        "flights": flights_doc,
        "bench": bench_doc,
        "skipped": skipped,
    }
    with _writing(out):
        write_json_atomic(root / "truth.json", index)

    err_console.print(
        f"wrote {len(flights_doc)} flights ({len(angles)} tether angles × static, rotating), "
        f"{len(bench_doc)} bench tests and {pipeline} into {root}",
        markup=False,
    )
    for s in skipped[:1]:
        err_console.print(f"skipped {s['what']} ({len(skipped)} times): {s['reason']}", markup=False)
    if json_out:
        emit_json({"out": str(root), **index, "pipeline": str(pipeline)})


@contextmanager
def _writing(out: Path) -> Iterator[None]:
    """Turn a failure to write into ``out`` into one sentence (exit code 2)."""
    from ..sim.export import OutputWriteError

    try:
        yield
    except OSError as err:
        where = err.filename or out
        raise OutputWriteError(
            f"cannot write {where}: {err.strerror or err}; choose another --out directory"
        ) from err


def simulate_system_dict() -> dict[str, Any]:
    """The ``[system]`` table of the simulated vehicles (the paper's)."""
    from ..model.params import SystemParams

    return dict(SystemParams().to_dict())


def _write_text_atomic(path: Path, text: str) -> None:
    import os
    import tempfile

    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
