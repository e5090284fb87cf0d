"""A user mapping TOML (--mapping) is tried before the packaged one: a lab's own mocap topic names."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from rotequil_logs.errors import ConfigError
from rotequil_logs.ingest import open_log
from rotequil_logs.sim.ros_writers import RosMessage, write_ros1_bag

runner = CliRunner()
T0_NS = 1_767_225_600_000_000_000

OVERRIDE = """
[[stream]]
kind = "pose"
type = "geometry_msgs/PoseStamped"
topic_pattern = '/lab/tracker/(?P<instance>[^/]+)/pose_enu'
[stream.columns]
x_m = "pose.position.x"
y_m = "pose.position.y"
z_m = "pose.position.z"
[stream.quaternion]
fields = ["pose.orientation.w", "pose.orientation.x", "pose.orientation.y", "pose.orientation.z"]
convert = "none"
"""


@pytest.fixture
def lab_bag(tmp_path: Path) -> Path:
    msgs = []
    for i in range(50):
        t = T0_NS + i * 20_000_000
        stamp = {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}
        for body, x in (("quad7", 1.0), ("quad8", -1.0)):
            msgs.append(
                RosMessage(
                    topic=f"/lab/tracker/{body}/pose_enu",
                    msgtype="geometry_msgs/msg/PoseStamped",
                    log_time_ns=t,
                    data={
                        "header": {"stamp": stamp, "frame_id": "world"},
                        "pose": {"position": {"x": x, "y": 0.0, "z": 0.01 * i}, "orientation": {"w": 1.0}},
                    },
                )
            )
    return write_ros1_bag(tmp_path / "lab.bag", msgs)


def test_override_names_the_bodies(lab_bag: Path, tmp_path: Path) -> None:
    assert not open_log(lab_bag).streams_of("pose")  # the packaged mapping does not know this lab's topics
    mapping = tmp_path / "lab.toml"
    mapping.write_text(OVERRIDE)
    log = open_log(lab_bag, mapping=mapping)
    assert [s.name for s in log.streams_of("pose")] == ["pose[quad7]", "pose[quad8]"]
    assert np.allclose(log.stream("pose[quad8]")["x_m"], -1.0)
    res = runner.invoke(app, ["info", str(lab_bag), "--mapping", str(mapping), "--json"])
    assert res.exit_code == 0, res.stderr
    assert "pose[quad7].x_m" in json.loads(res.stdout)["signals"]


def test_formats_without_override_say_so(tmp_path: Path) -> None:
    from .test_ulog_contract import write_known_ulog

    ulg = write_known_ulog(tmp_path / "k.ulg")
    mapping = tmp_path / "m.toml"
    mapping.write_text(OVERRIDE)
    with pytest.raises(ConfigError, match="takes no mapping override"):
        open_log(ulg, mapping=mapping)
    res = runner.invoke(app, ["info", str(ulg), "--mapping", str(mapping)])
    assert res.exit_code == 2 and "Traceback" not in res.stderr
