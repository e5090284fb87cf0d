"""A loaded mapping carries its rules, built once: the same answers as a plain document validated per call."""

from __future__ import annotations

import pickle
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.errors import ConfigError
from rotequil_logs.ingest.mapping import (
    LoadedMapping,
    TopicTable,
    apply_mapping,
    load_mapping,
    matching_kinds,
)
from rotequil_logs.ingest.ros_common import load_ros_mapping

FORMATS = ("ulog", "dataflash", "tlog", "ros", "crazyflie")


def _packaged_text(name: str) -> str:
    return (
        resources.files("rotequil_logs.ingest").joinpath(f"mappings/{name}.toml").read_text(encoding="utf-8")
    )


@pytest.mark.parametrize("name", FORMATS)
def test_packaged_mapping_is_the_file_as_written(name: str) -> None:
    m = load_mapping(name)
    assert isinstance(m, LoadedMapping)
    assert dict(m) == tomllib.loads(_packaged_text(name))


@pytest.mark.parametrize("name", FORMATS)
def test_rules_match_like_a_plain_document(name: str) -> None:
    loaded = load_mapping(name)
    plain = tomllib.loads(_packaged_text(name))  # a plain dict: validated and built on each call
    probes = {(r.get("topic") or "", r.get("type") or "") for r in plain["stream"]}
    probes |= {("/vrpn_client_node/quad1/pose", "geometry_msgs/PoseStamped"), ("nothing", "")}
    for topic, msgtype in sorted(probes):
        assert matching_kinds(loaded, topic, msgtype) == matching_kinds(plain, topic, msgtype)


def test_streams_equal_with_a_plain_document() -> None:
    n = 5
    table = TopicTable(
        name="battery_status",
        instance=0,
        t_s=np.arange(n, dtype=np.float64),
        fields={"voltage_v": np.linspace(16.0, 15.0, n), "current_a": np.array([-1.0, 2.0, 3.0, 4.0, 5.0])},
    )
    loaded = apply_mapping(load_mapping("ulog"), [table], source="x", sha256="0")
    plain = apply_mapping(tomllib.loads(_packaged_text("ulog")), [table], source="x", sha256="0")
    assert loaded.keys() == plain.keys() and loaded
    for key, s in loaded.items():
        assert s.columns.keys() == plain[key].columns.keys()
        for col, v in s.columns.items():
            np.testing.assert_array_equal(v, plain[key].columns[col])


def test_each_load_is_its_own_document() -> None:
    a, b = load_mapping("ros"), load_mapping("ros")
    a["stream"].clear()
    assert b["stream"] and load_mapping("ros")["stream"]


def test_read_only_and_picklable() -> None:
    m = load_mapping("ulog")
    with pytest.raises(TypeError, match="read-only"):
        m["stream"] = []
    with pytest.raises(TypeError, match="read-only"):
        m.update({"stream": []})
    back = pickle.loads(pickle.dumps(m))
    assert isinstance(back, LoadedMapping) and back == m and back.rules == m.rules


def test_bad_document_still_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[[stream]]\nkind = "battery"\ntopic = "b"\n[stream.columns]\nvoltage_v = 3\n')
    with pytest.raises(ConfigError, match=r"bad\.toml.*stream\[0\]\.columns\.voltage_v"):
        load_mapping(bad)
    with pytest.raises(ConfigError, match=r"stream\[0\]\.columns\.voltage_v"):
        load_ros_mapping(bad)
    with pytest.raises(ConfigError, match=r"stream\[0\]\.columns\.voltage_v"):
        LoadedMapping(tomllib.loads(bad.read_text()))
