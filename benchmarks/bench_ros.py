"""ROS-side ingest speed: MCAP (uncompressed, zstd), ROS 1 bag and ROS 2 sqlite3 bag, fast vs reference.

Run: ``python benchmarks/bench_ros.py [--size-mb 100] [--only mcap,mcap-zstd,ros1,ros2] [--no-campaign]``
(``--methods``: which of raw, reference, library, fast; ``--repeat N``: best of N per method, the
methods alternated; ``--workdir DIR``: generate the logs there once and reuse them on later runs;
``--baseline CHECKOUT``: also time ``fast`` with another checkout's package, as ``baseline``,
alternated with this one's, for a before/after in the same run).

1. Logs: the project's simulator flies one rotating formation flight
   (``simulate_flight`` + ``export_flight``, 60 s hover) and writes it as MCAP,
   ROS 1 bag and ROS 2 sqlite3 bag; each recording is then tiled in time
   (the serialised messages repeated, shifted by the flight's length, with the
   format's own writer) until the file is about ``--size-mb`` MB (default 100).
   ``--mix mavros`` adds the IMU, ``/tf`` and GPS topics a real mavros recording
   also carries (:func:`_mavros_mix`).
   Everything is written under a temporary directory, removed at the end.
2. On each file, each in a fresh process (so peak RSS is its own), after imports:
   ``raw`` reads the file's bytes (the floor); ``reference`` extracts the
   same signals with the format's own library into pandas (mcap +
   mcap-ros2-support's decoder; rosbags ``AnyReader`` + ``deserialize``);
   ``library`` is ``open_log(engine="library")``; ``fast`` is
   ``open_log(engine="fast")``. Printed: seconds, MB/s, messages/s (all
   messages of the file), peak RSS and the ratio reference / fast.
3. ``run_campaign(jobs=2)`` against ``jobs=1`` on ``pipelines/demo.toml``
   (each in a fresh process, after one untimed warm-up run of the campaign in it,
   so imports are paid before timing; forked workers inherit them).

Not a test: nothing asserts on time.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
WANTED_TYPES = (
    "sensor_msgs/msg/BatteryState",
    "geometry_msgs/msg/PoseStamped",
    "nav_msgs/msg/Odometry",
    "sensor_msgs/msg/Imu",  # only in --mix mavros
)


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


# ----------------------------------------------------------------------------- generation


def _messages_of(path: Path, fmt: str) -> tuple[list[Any], list[tuple[str, str, str, int, bytes]]]:
    """(connections/channels, [(topic, msgtype, key, t_ns, raw)]) of a small simulated log."""
    msgs: list[tuple[str, str, str, int, bytes]] = []
    if fmt == "mcap":
        from mcap.reader import make_reader

        with path.open("rb") as fh:
            r = make_reader(fh)
            for schema, ch, m in r.iter_messages():
                msgs.append((ch.topic, schema.name if schema else "", str(ch.id), m.log_time, m.data))
            summary = r.get_summary()
            assert summary is not None
            return [summary], msgs
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        conns = list(r.connections)
        for c, t, raw in r.messages():
            msgs.append((c.topic, c.msgtype, str(c.id), t, bytes(raw)))
    return conns, msgs


def _logs(workdir: Path, size_mb: float, mix: str) -> dict[str, Path]:
    """The generated logs in ``workdir``: reused when a previous run left them there (same size and mix)."""
    stamp = workdir / "bench-ros.json"
    if stamp.is_file():
        saved = json.loads(stamp.read_text())
        same = saved.get("size_mb") == size_mb and saved.get("mix", "sim") == mix
        if same and all(Path(p).exists() for p in saved["files"].values()):
            return {k: Path(p) for k, p in saved["files"].items()}
    workdir.mkdir(parents=True, exist_ok=True)
    files = generate(workdir, size_mb, mix)
    stamp.write_text(
        json.dumps({"size_mb": size_mb, "mix": mix, "files": {k: str(p) for k, p in files.items()}})
    )
    return files


def _mavros_mix(flight: Any, ros_version: int) -> list[Any]:
    """The simulator's mavros topics plus what a real mavros recording also carries.

    Added (each from the simulated vehicle): ``/quad1/mavros/imu/data``
    (``sensor_msgs/Imu``, 50 Hz: mapped to attitude), ``/tf``
    (``tf2_msgs/TFMessage``, one transform, 50 Hz: a sequence of messages, only
    counted) and ``/quad1/mavros/global_position/global`` (``sensor_msgs/NavSatFix``,
    5 Hz: not mapped, only counted).
    """
    from rotequil_logs.sim import ros_writers as ros
    from rotequil_logs.sim.export_formats import ros_vehicle_messages, vehicle_view

    msgs = ros_vehicle_messages(flight, "quad1", ros_version=ros_version)  # type: ignore[arg-type]
    view = vehicle_view(flight, "quad1")
    fast = view.every(50.0)
    for j, ns in zip(fast.tolist(), view.utc_ns(view.t_s[fast]).tolist(), strict=True):
        q, pos = view.attitude_q[j], view.position_m[j]
        imu = ros.imu(ns, q, view.rates_flu_rad_s[j], [0.0, 0.0, 9.81], frame_id="base_link")
        msgs.append(ros.RosMessage("/quad1/mavros/imu/data", "sensor_msgs/msg/Imu", ns, imu))
        transform = {
            "header": ros.header(ns, "map"),
            "child_frame_id": "base_link",
            "transform": {
                "translation": {"x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2])},
                "rotation": {"w": float(q[0]), "x": float(q[1]), "y": float(q[2]), "z": float(q[3])},
            },
        }
        msgs.append(ros.RosMessage("/tf", "tf2_msgs/msg/TFMessage", ns, {"transforms": [transform]}))
    slow = view.every(5.0)
    for j, ns in zip(slow.tolist(), view.utc_ns(view.t_s[slow]).tolist(), strict=True):
        fix = {
            "header": ros.header(ns, "gps"),
            "latitude": 47.397742 + float(view.position_m[j][1]) / 111_320.0,
            "longitude": 8.545594 + float(view.position_m[j][0]) / 75_000.0,
            "altitude": 488.0 + float(view.position_m[j][2]),
            "position_covariance": [0.0] * 9,
            "position_covariance_type": 2,
        }
        msgs.append(
            ros.RosMessage("/quad1/mavros/global_position/global", "sensor_msgs/msg/NavSatFix", ns, fix)
        )
    return sorted(msgs, key=lambda m: m.log_time_ns)


def generate(out: Path, size_mb: float, mix: str = "sim") -> dict[str, Path]:
    """Simulated logs tiled to about ``size_mb`` MB each (see the module docstring).

    ``mix``: ``sim``, the simulator's export (battery, pose, odometry, state,
    extended state, rosout); ``mavros``, the same plus IMU, ``/tf`` and GPS
    topics (:func:`_mavros_mix`).
    """
    from rotequil_logs.sim.export import export_flight
    from rotequil_logs.sim.flight import simulate_flight

    flight = simulate_flight("rotating", 60.0, hover_s=60.0, seed=3, name="bench")
    small: dict[str, Path] = {}
    if mix == "mavros":
        from rotequil_logs.sim import ros_writers as ros

        for fmt in ("mcap", "ros1", "ros2"):
            (out / f"small_{fmt}").mkdir(parents=True, exist_ok=True)
        defs = {"tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n"}
        msgs2 = _mavros_mix(flight, 2)
        small["mcap"] = ros.write_mcap_ros2(out / "small_mcap" / "mix.mcap", msgs2, definitions=defs)
        small["ros1"] = ros.write_ros1_bag(
            out / "small_ros1" / "mix.bag", _mavros_mix(flight, 1), definitions=defs
        )
        small["ros2"] = ros.write_ros2_bag(out / "small_ros2" / "mix", msgs2, definitions=defs)
    else:
        for fmt in ("mcap", "ros1", "ros2"):
            res = export_flight(flight, out / f"small_{fmt}", format=fmt, vehicles=["quad1"])
            small[fmt] = Path(res.logs[0].path)
    files: dict[str, Path] = {}
    target = int(size_mb * 1e6)
    for name, compression in (("mcap", "none"), ("mcap-zstd", "zstd")):
        files[name] = _tile_mcap(small["mcap"], out / f"{name}.mcap", target, compression)
    files["ros1"] = _tile_bag1(small["ros1"], out / "big.bag", target)
    files["ros2"] = _tile_ros2(small["ros2"], out / "big_ros2", target)
    return files


def _span(msgs: list[tuple[str, str, str, int, bytes]]) -> int:
    ts = [m[3] for m in msgs]
    return max(ts) - min(ts) + 10_000_000


def _tile_mcap(src: Path, dst: Path, target: int, compression: str) -> Path:
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    with src.open("rb") as fh:
        r = make_reader(fh)
        header = r.get_header()
        items = list(r.iter_messages())
    span = _span([("", "", "", m.log_time, b"") for _s, _c, m in items])
    per_copy = sum(len(m.data) + 31 for _s, _c, m in items)
    copies = max(1, target // per_copy)
    with dst.open("wb") as fout:
        w = Writer(fout, compression=CompressionType[compression.upper()])
        w.start(profile=header.profile, library=header.library)
        sids: dict[int, int] = {}
        cids: dict[int, int] = {}
        for s, c, _m in items:
            if s is not None and s.id not in sids:
                sids[s.id] = w.register_schema(s.name, s.encoding, s.data)
            if c.id not in cids:
                cids[c.id] = w.register_channel(c.topic, c.message_encoding, sids.get(c.schema_id, 0))
        for k in range(copies):
            shift = k * span
            for _s, c, m in items:
                w.add_message(
                    cids[c.id], m.log_time + shift, _restamp(m.data, shift, cdr=True), m.publish_time + shift
                )
        w.finish()
    return dst


def _restamp(raw: bytes, shift_ns: int, *, cdr: bool) -> bytes:
    """Shift a header stamp (the first 8 bytes after the CDR header / the ROS 1 seq) by ``shift_ns``."""
    off = 4  # CDR: after the encapsulation header; ROS 1: after the header's seq
    if len(raw) < off + 8:
        return raw
    sec = int.from_bytes(raw[off : off + 4], "little", signed=cdr)
    nsec = int.from_bytes(raw[off + 4 : off + 8], "little")
    if sec <= 0 or nsec >= 1_000_000_000:
        return raw
    total = sec * 1_000_000_000 + nsec + shift_ns
    new = (total // 1_000_000_000).to_bytes(4, "little", signed=cdr) + (total % 1_000_000_000).to_bytes(
        4, "little"
    )
    return raw[:off] + new + raw[off + 8 :]


def _tile_bag1(src: Path, dst: Path, target: int) -> Path:
    from rosbags.rosbag1 import Writer

    conns, msgs = _messages_of(src, "ros1")
    span = _span(msgs)
    per_copy = sum(len(m[4]) + 60 for m in msgs)
    copies = max(1, target // per_copy)
    with Writer(dst) as w:
        out = {
            str(c.id): w.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest)
            for c in conns
        }
        for k in range(copies):
            shift = k * span
            for _topic, _typ, key, t, raw in msgs:
                w.write(out[key], t + shift, _restamp(raw, shift, cdr=False))
    return dst


def _tile_ros2(src: Path, dst: Path, target: int) -> Path:
    from rosbags.rosbag2 import Writer

    conns, msgs = _messages_of(src, "ros2")
    span = _span(msgs)
    per_copy = sum(len(m[4]) + 40 for m in msgs)
    copies = max(1, target // per_copy)
    from rotequil_logs.ingest.rosbag import _typestore

    store = _typestore()
    with Writer(dst, version=8) as w:
        out = {str(c.id): w.add_connection(c.topic, c.msgtype, typestore=store) for c in conns}
        for k in range(copies):
            shift = k * span
            for _topic, _typ, key, t, raw in msgs:
                w.write(out[key], t + shift, _restamp(raw, shift, cdr=True))
    return dst


# ----------------------------------------------------------------------------- one measurement


def _reference(path: Path, kind: str) -> int:
    """The format's own library extracting the wanted types' fields into pandas; returns rows."""
    import pandas as pd

    from rotequil_logs.ingest.ros_common import flatten_message

    rows: dict[str, list[dict[str, Any]]] = {}
    if kind.startswith("mcap"):
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        with path.open("rb") as fh:
            r = make_reader(fh, decoder_factories=[DecoderFactory()])
            summary = r.get_summary()
            assert summary is not None
            topics = [
                c.topic
                for c in summary.channels.values()
                if summary.schemas[c.schema_id].name in WANTED_TYPES
            ]
            for _s, ch, m, msg in r.iter_decoded_messages(topics=topics):
                rows.setdefault(ch.topic, []).append({"t": m.log_time, **flatten_message(msg)})
    else:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
            conns = [c for c in r.connections if c.msgtype in WANTED_TYPES]
            for c, t, raw in r.messages(connections=conns):
                rows.setdefault(c.topic, []).append(
                    {"t": t, **flatten_message(r.deserialize(raw, c.msgtype))}
                )
    frames = {k: pd.DataFrame(v) for k, v in rows.items()}
    return sum(len(f) for f in frames.values())


def one(method: str, path: Path, kind: str) -> dict[str, Any]:
    """Time one method on one file (in this process, after its imports)."""
    import numpy  # noqa: F401
    import pandas  # noqa: F401

    from rotequil_logs.ingest import open_log

    if method in ("library", "fast", "reference"):
        import mcap.reader  # noqa: F401
        import mcap_ros2.decoder  # noqa: F401
        import rosbags.highlevel
        import rosbags.rosbag1  # noqa: F401

        import rotequil_logs.ingest.fast.mcap
        import rotequil_logs.ingest.fast.ros2
        import rotequil_logs.ingest.fast.rosbag1
        import rotequil_logs.ingest.mcap
        import rotequil_logs.ingest.rosbag  # noqa: F401
        from rotequil_logs.ingest import READERS, get_reader

        for name in READERS:  # open_log sniffs with every adapter in turn: their imports come first too
            get_reader(name)
    rss0 = _peak_rss_mb()
    cpu = time.process_time()
    t = time.perf_counter()
    n = 0
    if method == "raw":
        files = sorted(path.rglob("*")) if path.is_dir() else [path]
        n = sum(len(f.read_bytes()) for f in files if f.is_file())
    elif method == "reference":
        n = _reference(path, kind)
    else:
        log = open_log(path, engine=method)  # type: ignore[arg-type]
        n = sum(len(s) for s in log.streams.values())
    dt = time.perf_counter() - t
    return {
        "seconds": dt,
        "cpu_seconds": time.process_time() - cpu,
        "n": n,
        "peak_rss_mb": _peak_rss_mb(),
        "rss_before_mb": rss0,
    }


def _count_messages(path: Path, kind: str) -> int:
    from rotequil_logs.ingest import open_log

    return sum(t.count for t in open_log(path, engine="fast").topics)


def _size(path: Path) -> int:
    return (
        sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
        if path.is_dir()
        else path.stat().st_size
    )


def _sub(args: list[str], repo: Path = REPO) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(repo)}
    out = subprocess.run(
        [sys.executable, __file__, *args], capture_output=True, text=True, env=env, check=True, cwd=repo
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def campaign(jobs: int) -> dict[str, Any]:
    from rotequil_logs.config import load_pipeline
    from rotequil_logs.pipeline import run_campaign

    cfg = load_pipeline(REPO / "pipelines" / "demo.toml")
    import rotequil_logs.ingest.mcap
    import rotequil_logs.ingest.rosbag
    import rotequil_logs.ingest.ulog  # noqa: F401

    run_campaign(cfg)  # warm: every stage's imports and caches, inherited by forked workers
    t = time.perf_counter()
    res = run_campaign(cfg, jobs=jobs)
    return {"seconds": time.perf_counter() - t, "flights": len(res.flights), "peak_rss_mb": _peak_rss_mb()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--size-mb", type=float, default=100.0, help="size of each generated log, MB (default 100)"
    )
    ap.add_argument(
        "--only", default="mcap,mcap-zstd,ros1,ros2", help="comma-separated: mcap,mcap-zstd,ros1,ros2"
    )
    ap.add_argument("--methods", default="raw,reference,library,fast")
    ap.add_argument(
        "--mix",
        choices=("sim", "mavros"),
        default="sim",
        help="topics: the simulator's export (sim) or also IMU, /tf and GPS as mavros records them",
    )
    ap.add_argument("--repeat", type=int, default=1, help="runs per method, best kept (default 1)")
    ap.add_argument("--workdir", type=Path, help="generate the logs here once and reuse them (kept)")
    ap.add_argument("--baseline", type=Path, help="another checkout: its fast path is timed too")
    ap.add_argument("--no-campaign", action="store_true")
    ap.add_argument("--one", nargs=3, metavar=("METHOD", "PATH", "KIND"), help=argparse.SUPPRESS)
    ap.add_argument("--campaign-jobs", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(one(a.one[0], Path(a.one[1]), a.one[2])))
        return 0
    if a.campaign_jobs:
        print(json.dumps(campaign(a.campaign_jobs)))
        return 0
    print(
        f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, {os.uname().sysname} {os.uname().machine}"
    )
    with tempfile.TemporaryDirectory(prefix="bench-ros-") as tmp:
        t = time.perf_counter()
        files = {
            k: v for k, v in _logs(a.workdir or Path(tmp), a.size_mb, a.mix).items() if k in a.only.split(",")
        }
        print(f"logs ready in {time.perf_counter() - t:.1f} s")
        hdr = (
            f"{'file':10} {'MB':>6} {'msgs':>8} {'method':10} {'s':>7} {'cpu s':>7} {'MB/s':>7} {'msg/s':>10} "
            f"{'RSS MB':>7} {'ref/this':>8}"
        )
        print(hdr)
        for kind, path in files.items():
            mb = _size(path) / 1e6
            n_msgs = _count_messages(path, kind)
            methods = [(m, REPO, m) for m in a.methods.split(",")]
            if a.baseline is not None:
                methods.append(("baseline", a.baseline.resolve(), "fast"))
            res: dict[str, dict[str, Any]] = {}
            for _ in range(max(1, a.repeat)):
                for label, repo, m in methods:
                    r = _sub(["--one", m, str(path), kind], repo if label == "baseline" else REPO)
                    if label not in res or r["seconds"] < res[label]["seconds"]:
                        res[label] = r
            ref = res.get("reference", {}).get("seconds")
            for m, r in res.items():
                s = r["seconds"]
                ratio = f"{ref / s:8.1f}" if ref else ""
                print(
                    f"{kind:10} {mb:6.1f} {n_msgs:8d} {m:10} {s:7.3f} {r['cpu_seconds']:7.3f} {mb / s:7.1f} "
                    f"{n_msgs / s:10.0f} "
                    f"{r['peak_rss_mb']:7.0f} {ratio}"
                )
    if not a.no_campaign:
        one_job = _sub(["--campaign-jobs", "1"])
        two_jobs = _sub(["--campaign-jobs", "2"])
        print(
            f"sample campaign ({one_job['flights']} flights): jobs=1 {one_job['seconds']:.2f} s, "
            f"jobs=2 {two_jobs['seconds']:.2f} s, speed-up {one_job['seconds'] / two_jobs['seconds']:.2f}x"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
