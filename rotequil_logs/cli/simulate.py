"""``rotequil-logs simulate`` and ``simulate-campaign``: realistic synthetic flights with known truth.

Heavy modules (numpy, scipy, the simulator, the writers) are imported inside the commands so
that ``rotequil-logs --help`` stays light.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from ..errors import ModelDomainError
from ..vocab import FORMAT_ALIASES, WRITABLE_FORMATS, FlightMode
from ._common import emit_json, err_console, parse_angle_range, user_errors
from ._system import (
    AirDensityOpt,
    ParamsOpt,
    PayloadMassOpt,
    QuadMassOpt,
    RotorRadiusOpt,
    RotorsOpt,
    TetherLengthOpt,
    resolve_system,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..model.params import SystemParams
    from ..sim.export import ExportResult
    from ..sim.flight import FlightSim

__all__ = ["FORMATS", "parse_betas", "simulate", "simulate_campaign"]

#: Output formats, as ``--format`` takes them (the keys of :data:`rotequil_logs.sim.export.EXPORTERS`).
FORMATS = WRITABLE_FORMATS
#: Vehicles of the simulated system, in order.
_VEHICLES = ("quad1", "quad2")


def parse_betas(text: str) -> list[float]:
    """Parse ``--betas START:STOP:STEP`` (deg, at most 50 angles) or one angle.

    Examples
    --------
    >>> parse_betas("30:60:7.5")
    [30.0, 37.5, 45.0, 52.5, 60.0]
    >>> parse_betas("45")
    [45.0]
    """
    return parse_angle_range(text, option="--betas", example="30:60:7.5", max_angles=50, allow_single=True)


def _files(result: ExportResult) -> list[dict[str, Any]]:
    return [
        {"path": str(lg.path), "kind": lg.kind, "vehicle": lg.vehicle, "format": lg.format}
        for lg in result.logs
    ]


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


_FORMAT_HELP = (
    f"Output format: {', '.join(FORMATS)}; older spellings accepted: "
    + ", ".join(f"{a} = {f}" for a, f in FORMAT_ALIASES.items() if f in FORMATS)
    + "."
)


def _system(params_file: Path | None, **flags: float | int | None) -> SystemParams:
    params, _ = resolve_system(params_file, {f"{k}": v for k, v in flags.items()})
    return params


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
    format: Annotated[str, typer.Option("--format", metavar="FORMAT", help=_FORMAT_HELP)] = "ulog",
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
    quad_mass: QuadMassOpt = None,
    payload_mass: PayloadMassOpt = None,
    tether_length: TetherLengthOpt = None,
    rotor_radius: RotorRadiusOpt = None,
    rotors: RotorsOpt = None,
    air_density: AirDensityOpt = None,
    params_file: ParamsOpt = None,
    json_out: Annotated[
        bool,
        typer.Option(
            "--json", help="Write one JSON document {out, flight, files, truth, windows} to stdout."
        ),
    ] = False,
) -> None:
    """Simulate one flight of the two-quadrotor tethered-payload system and write its logs plus truth.json."""
    from ..sim.campaign import WINDOW_LAST_S, hover_windows
    from ..sim.export import check_mocap, export_flight, get_exporter
    from ..sim.flight import simulate_flight
    from ..sim.powertrain import MotionCapture

    if mode == "static" and omega is not None:
        raise ModelDomainError("--omega is for a rotating flight; drop it or pass --mode rotating")
    system = _system(
        params_file,
        quad_mass_kg=quad_mass,
        payload_mass_kg=payload_mass,
        tether_length_m=tether_length,
        rotor_radius_m=rotor_radius,
        rotors=rotors,
        air_density_kg_m3=air_density,
    )
    exporter = get_exporter(format)
    exporter.check()  # fail before simulating
    if mocap:
        check_mocap(exporter.name)
    with err_console.status("simulating", spinner="dots"):
        sim = simulate_flight(
            mode,
            beta,
            omega_rad_s=omega,
            hover_s=duration_hover,
            seed=seed,
            name=name,
            system=system,
            mocap=MotionCapture() if mocap else None,
        )
        names = list(_VEHICLES[:vehicles])
        with _writing(out):
            result = export_flight(
                sim, out, format=exporter.name, vehicles=names, mocap=mocap, mocap_required=mocap
            )
    last_s = WINDOW_LAST_S
    _print_flight(sim, result, names, last_s)
    if json_out:
        emit_json(
            {
                "out": str(out),
                "flight": sim.name,
                "mode": sim.mode,
                "beta_deg": sim.beta_deg,
                "omega_rad_s": sim.omega_rad_s,
                "format": exporter.name,
                "seed": seed,
                "system": system.to_dict(),
                "files": _files(result),
                "truth": str(result.truth_path),
                "windows": hover_windows(sim, names, last_s),
                "skipped": list(result.skipped),
                "cpu_s": sim.cpu_s,
            }
        )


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
    format: Annotated[str, typer.Option("--format", metavar="FORMAT", help=_FORMAT_HELP)] = "ulog",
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
    mocap_rate_hz: Annotated[
        float,
        typer.Option("--mocap-rate", metavar="HZ", help="Motion-capture rate (Hz).", min=1.0, max=1000.0),
    ] = 100.0,
    seed: Annotated[int, typer.Option("--seed", metavar="N", help="Noise seed of the campaign.")] = 1,
    quad_mass: QuadMassOpt = None,
    payload_mass: PayloadMassOpt = None,
    tether_length: TetherLengthOpt = None,
    rotor_radius: RotorRadiusOpt = None,
    rotors: RotorsOpt = None,
    air_density: AirDensityOpt = None,
    params_file: ParamsOpt = None,
    json_out: Annotated[
        bool,
        typer.Option("--json", help="Write one JSON document {out, flights, bench, pipeline} to stdout."),
    ] = False,
) -> None:
    """Simulate a paper-style campaign: static and ω* flights at each β, bench calibration data, a pipeline TOML."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from ..sim.campaign import write_campaign

    angles = parse_betas(betas)
    system = _system(
        params_file,
        quad_mass_kg=quad_mass,
        payload_mass_kg=payload_mass,
        tether_length_m=tether_length,
        rotor_radius_m=rotor_radius,
        rotors=rotors,
        air_density_kg_m3=air_density,
    )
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
        task = progress.add_task("campaign", total=None)

        def step(description: str, done: int, total: int) -> None:
            progress.update(task, description=description, completed=done, total=total)

        index = write_campaign(
            out,
            angles,
            format=format,
            system=system,
            duration_hover_s=duration_hover,
            mocap=mocap,
            mocap_rate_hz=mocap_rate_hz,
            seed=seed,
            on_step=step,
        )
    pipeline = out / index["pipeline"]
    err_console.print(
        f"wrote {len(index['flights'])} flights ({len(index['betas_deg'])} tether angles × static, rotating), "
        f"{len(index['bench'])} bench tests and {pipeline} into {out}",
        markup=False,
    )
    skipped = index["skipped"]
    for s in skipped[:1]:
        err_console.print(f"skipped {s['what']} ({len(skipped)} times): {s['reason']}", markup=False)
    if json_out:
        emit_json({"out": str(out), **index, "pipeline": str(pipeline)})


@contextmanager
def _writing(out: Path) -> Iterator[None]:
    """Turn a failure to write into ``out`` into one sentence (exit code 2)."""
    from ..errors import StoreError
    from ..sim.export import OutputWriteError

    try:
        yield
    except OutputWriteError:
        raise
    except StoreError as err:  # from the atomic writers: already names the file and the cause
        raise OutputWriteError(f"{str(err).rstrip('.')}; choose another --out directory") from err
    except OSError as err:
        where = err.filename or out
        raise OutputWriteError(
            f"cannot write {where}: {err.strerror or err}; choose another --out directory"
        ) from err
