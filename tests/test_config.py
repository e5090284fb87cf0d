"""Validated configuration: every bad file is exit 2 and one sentence naming the file and the key."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from rotequil_logs.config import (
    MappingDoc,
    ParamsFile,
    SystemConfig,
    load_params,
    load_pipeline,
    parse_config,
    validate_mapping,
)
from rotequil_logs.errors import ConfigError
from rotequil_logs.ingest.mapping import load_mapping
from rotequil_logs.model import SystemParams
from rotequil_logs.sim.campaign import pipeline_toml

REPO = Path(__file__).resolve().parents[1]
SAMPLE_CAMPAIGN = REPO / "sample_data" / "campaign"
SAMPLE_BAG = REPO / "sample_data" / "formats" / "bag" / "static_b45_quad1.bag"
G = 9.81

runner = CliRunner()


def one_sentence(result: Any, *must: str) -> str:
    """The CLI failed as a user error: exit 2, nothing on stdout, one line on stderr holding ``must``."""
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr)
    assert result.stdout == ""
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    line: str = lines[0]
    assert line.startswith("error: ") and line.endswith("."), line
    for text in must:
        assert text in line, (text, line)
    return line


def write(path: Path, text: str | bytes) -> Path:
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


#: A PNG header: not UTF-8 (0x89 is not a valid start byte).
BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe"

# ----------------------------------------------------------------------------- --params files

#: (file content, what the one sentence must say besides the file's path)
BAD_PARAMS: dict[str, tuple[str | bytes, tuple[str, ...]]] = {
    "unknown-key": (
        "[system]\nquad_mass = 1.0\n",
        ("unknown key system.quad_mass", "did you mean 'quad_mass_kg'?"),
    ),
    "unknown-table": ("[system]\n[windw]\nlast_s = 10\n", ("unknown key windw", "did you mean 'window'?")),
    "wrong-type": (
        '[system]\npayload_mass_kg = "heavy"\n',
        ("system.payload_mass_kg is 'heavy'", "a number"),
    ),
    "bool-is-not-a-number": ("[system]\nrotors = true\n", ("system.rotors is true", "a whole number")),
    "fractional-rotors": ("[system]\nrotors = 4.5\n", ("system.rotors is 4.5", "a whole number")),
    "out-of-range": (
        "[system]\nrotor_radius_m = -0.1\n",
        ("system.rotor_radius_m is -0.1", "greater than 0"),
    ),
    "window-out-of-range": ("[system]\n[window]\nlast_s = -5\n", ("window.last_s is -5", "greater than 0")),
    "unknown-phase": ('[system]\n[window]\nphase = "hovr"\n', ("window.phase is 'hovr'", "'hover'")),
    "no-system": ("quad_mass_kg = 1.0\n", ("no [system] table", "quad_mass_kg")),
    "system-not-a-table": ("system = 3\n", ("system is 3", "expected a table")),
    "toml-syntax": ("[system\nquad_mass_kg = 1\n", ("is not valid TOML", "line 1")),
    "binary": (BINARY, ("is not a text file", "not UTF-8")),
}


@pytest.mark.parametrize("case", sorted(BAD_PARAMS))
def test_model_params_errors_are_one_sentence(tmp_path: Path, case: str) -> None:
    content, must = BAD_PARAMS[case]
    path = write(tmp_path / f"{case}.toml", content)
    one_sentence(runner.invoke(app, ["model", "--beta", "60", "--params", str(path)]), str(path), *must)
    with pytest.raises(ConfigError, match=re.escape(str(path))):
        load_params(path)


def test_missing_params_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    one_sentence(
        runner.invoke(app, ["model", "--beta", "60", "--params", str(missing)]),
        str(missing),
        "does not exist",
    )
    one_sentence(runner.invoke(app, ["model", "--beta", "60", "--params", str(tmp_path)]), "is a directory")


@pytest.mark.parametrize("case", ["unknown-key", "wrong-type", "out-of-range", "binary", "toml-syntax"])
def test_simulate_params_errors_are_one_sentence(tmp_path: Path, case: str) -> None:
    content, must = BAD_PARAMS[case]
    path = write(tmp_path / f"{case}.toml", content)
    for command in (
        ["simulate", "--mode", "static", "--beta", "45"],
        ["simulate-campaign", "--betas", "45"],
    ):
        out = tmp_path / "out"
        one_sentence(
            runner.invoke(app, [*command, "--params", str(path), "--out", str(out)]), str(path), *must
        )
        assert not out.exists()  # refused before anything was simulated or written


def test_params_file_sets_what_model_and_simulate_use(tmp_path: Path) -> None:
    path = write(
        tmp_path / "p.toml",
        "[system]\npayload_mass_kg = 0.8\nrotors = 6\n[window]\nlast_s = 5\n[segmentation]\nmin_hover_s = 2\n",
    )
    loaded = load_params(path)
    assert loaded.params == SystemParams(payload_mass_kg=0.8, rotors=6)
    assert loaded.window.last_s == 5 and loaded.segmentation.min_hover_s == 2
    # model: the rotating thrust is vertical, T* = m_p g / 2 + m_q g; P = T^1.5 / (r sqrt(2 pi rho N))
    res = runner.invoke(app, ["model", "--beta", "45", "--params", str(path), "--json"])
    assert res.exit_code == 0, res.stderr
    row = json.loads(res.stdout)["rows"][0]
    thrust = 0.8 * G / 2 + 0.7 * G
    assert row["power_rotating_w"] == pytest.approx(thrust**1.5 / (0.1 * math.sqrt(2 * math.pi * 1.225 * 6)))
    # simulate: the simulated system is the file's, a flag overrides it
    res = runner.invoke(
        app,
        ["simulate", "--mode", "rotating", "--beta", "45", "--duration-hover", "1", "--vehicles", "1",
         "--params", str(path), "--quad-mass", "0.9", "--out", str(tmp_path / "sim"), "--json"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert (doc["system"]["payload_mass_kg"], doc["system"]["quad_mass_kg"], doc["system"]["rotors"]) == (
        0.8,
        0.9,
        6,
    )
    beta = math.radians(45.0)
    assert doc["omega_rad_s"] == pytest.approx(
        math.sqrt(0.8 * G / (2 * 0.9 * 1.0 * math.cos(beta))), rel=1e-9
    )
    thrust = 0.8 * G / 2 + 0.9 * G
    model_w = thrust**1.5 / (0.1 * math.sqrt(2 * math.pi * 1.225 * 6))
    assert doc["windows"]["quad1"]["model_power_w"] == pytest.approx(model_w, rel=1e-9)


def test_system_config_matches_system_params() -> None:
    assert set(SystemConfig.model_fields) == set(SystemParams().to_dict())
    assert SystemConfig().to_params() == SystemParams()
    assert SystemParams.from_mapping({"tether_length_m": 2}) == SystemParams(tether_length_m=2.0)
    with pytest.raises(
        ConfigError, match=r"^a\.toml: system\.rotors is 0; expected greater than or equal to 1\.$"
    ):
        parse_config(ParamsFile, {"system": {"rotors": 0}}, source="a.toml")


# ----------------------------------------------------------------------------- mappings

GOOD_RULE = '[[stream]]\nkind = "battery"\ntype = "sensor_msgs/BatteryState"\n[stream.columns]\nvoltage_v = "voltage"\n'

BAD_MAPPINGS: dict[str, tuple[str | bytes, tuple[str, ...]]] = {
    "bad-regex": (
        '[[stream]]\nkind = "pose"\ntopic_pattern = "/lab/(?P<instance>[^/]+"\ncolumns = { x_m = "x" }\n',
        ("stream[0].topic_pattern", "expected a regular expression", "missing )"),
    ),
    "column-not-a-table": (
        '[[stream]]\nkind = "battery"\ntopic = "/bat"\n[stream.columns]\ncurrent_a = 3\n',
        ("stream[0].columns.current_a is 3", "a table with a 'field' key"),
    ),
    "quaternion-not-a-table": (
        '[[stream]]\nkind = "attitude"\ntopic = "/att"\nquaternion = "q"\n',
        ("stream[0].quaternion is 'q'", "expected a table"),
    ),
    "quaternion-three-fields": (
        '[[stream]]\nkind = "attitude"\ntopic = "/att"\nquaternion = { fields = ["w", "x", "y"] }\n',
        ("stream[0].quaternion.fields is an array", "at least 4"),
    ),
    "missing-prefix": (
        '[[stream]]\nkind = "esc"\ntopic = "/esc"\ncolumns = { current_a = "i" }\neach_index = { max = 4 }\n',
        ("stream[0].each_index.prefix is missing",),
    ),
    "unknown-key": (
        GOOD_RULE
        + '[[stream]]\nkind = "pose"\ntopic_patern = "/a/(?P<instance>.+)"\ncolumns = { x_m = "x" }\n',
        ("unknown key stream[1].topic_patern", "did you mean 'topic_pattern'?"),
    ),
    "unknown-column": (
        '[[stream]]\nkind = "battery"\ntopic = "/bat"\ncolumns = { curent_a = "i" }\n',
        ("stream[0].columns", "'curent_a' is not a battery column", "did you mean 'current_a'?"),
    ),
    "unknown-kind": (
        '[[stream]]\nkind = "batery"\ntopic = "/bat"\ncolumns = { current_a = "i" }\n',
        ("stream[0].kind is 'batery'", "did you mean 'battery'?"),
    ),
    "unknown-origin": (
        '[[stream]]\nkind = "pose"\ntopic = "/p"\norigin = "mocap"\ncolumns = { x_m = "x" }\n',
        ("stream[0].origin is 'mocap'", "expected 'onboard' or 'external'"),
    ),
    "matches-nothing": (
        '[[stream]]\nkind = "battery"\ncolumns = { current_a = "i" }\n',
        ("stream[0]", "topic"),
    ),
    "vehicle-pattern-without-group": (
        '[bodies]\nvehicle_patterns = ["^/vicon/[^/]+/"]\n',
        ("bodies.vehicle_patterns[0]", "(?P<vehicle>...)"),
    ),
    "toml-syntax": ('[[stream]\nkind = "battery"\n', ("is not valid TOML",)),
    "binary": (BINARY, ("is not a text file",)),
}


@pytest.mark.parametrize("case", sorted(BAD_MAPPINGS))
def test_info_mapping_errors_are_one_sentence(tmp_path: Path, case: str) -> None:
    content, must = BAD_MAPPINGS[case]
    path = write(tmp_path / f"{case}.toml", content)
    one_sentence(runner.invoke(app, ["info", str(SAMPLE_BAG), "--mapping", str(path)]), str(path), *must)
    with pytest.raises(
        ConfigError, match="^mapping " if case in ("toml-syntax", "binary") else "^" + str(path)
    ):
        load_mapping(path)


def test_missing_mapping_file(tmp_path: Path) -> None:
    missing = tmp_path / "lab.toml"
    one_sentence(
        runner.invoke(app, ["info", str(SAMPLE_BAG), "--mapping", str(missing)]),
        str(missing),
        "does not exist",
    )


def test_a_good_user_mapping_still_works(tmp_path: Path) -> None:
    path = write(tmp_path / "ok.toml", GOOD_RULE)
    res = runner.invoke(app, ["info", str(SAMPLE_BAG), "--mapping", str(path), "--json"])
    assert res.exit_code == 0, res.stderr
    assert "battery[0].voltage_v" in json.loads(res.stdout)["signals"]


@pytest.mark.parametrize(
    "name", sorted(p.stem for p in (REPO / "rotequil_logs" / "ingest" / "mappings").glob("*.toml"))
)
def test_every_packaged_mapping_validates(name: str) -> None:
    doc = load_mapping(name)
    model = validate_mapping(doc, source=name)
    assert len(model.stream) == len(doc["stream"]) > 0
    # a packaged mapping with one key misspelt is refused
    broken = {**doc, "stream": [{**doc["stream"][0], "knd": doc["stream"][0]["kind"]}]}
    with pytest.raises(ConfigError, match=r"unknown key stream\[0\]\.knd \(did you mean 'kind'\?\)"):
        validate_mapping(broken, source=name)


def test_adapter_tables_named_after_formats_are_allowed() -> None:
    model = validate_mapping({"crazyflie": {"anything": 1}}, source="m")
    assert model.adapters == {"crazyflie": {"anything": 1}}
    with pytest.raises(ConfigError, match="unknown key crazyfly"):
        validate_mapping({"crazyfly": {}}, source="m")
    with pytest.raises(ConfigError, match=r"derive\[0\]: op select_rows needs in"):
        validate_mapping(
            {"derive": [{"op": "select_rows", "topic": "EV", "field": "Id", "into": "x"}]}, source="m"
        )
    assert MappingDoc.model_validate({}).stream == []


# ----------------------------------------------------------------------------- pipelines


@pytest.fixture
def campaign(tmp_path: Path) -> Path:
    """The sample campaign with the calibration records fitted to its bench (the repo's calibration/)."""
    root = shutil.copytree(SAMPLE_CAMPAIGN, tmp_path / "campaign")
    for vehicle in ("quad1", "quad2"):
        shutil.copy(REPO / "calibration" / f"{vehicle}.json", root / "calibration" / f"{vehicle}.json")
    return root / "pipelines" / "campaign.toml"


def test_load_pipeline_on_the_sample_campaign(campaign: Path) -> None:
    cfg = load_pipeline(campaign)
    index = json.loads((campaign.parents[1] / "truth.json").read_text())  # what the simulator says it wrote
    root = campaign.parents[1].resolve()
    assert [(f.name, f.mode, f.beta_deg) for f in cfg.flights] == [
        (f["name"], f["mode"], f["beta_deg"]) for f in index["flights"]
    ]
    for flight, truth in zip(cfg.flights, index["flights"], strict=True):
        every = [p for paths in flight.logs.values() for p in paths]
        assert sorted(p.relative_to(root).as_posix() for p in every) == sorted(truth["files"])
        assert all(p.is_absolute() and p.exists() for p in every)
        assert flight.vehicles == ["quad1", "quad2"]
        assert [p.name for p in flight.sources("quad2")] == [
            f"{flight.name}_quad2.ulg",
            f"{flight.name}_mocap.bag",
        ]
    assert [v.calibration for v in cfg.vehicles] == [
        root / "calibration" / f"{v}.json" for v in ("quad1", "quad2")
    ]
    assert cfg.params == SystemParams()  # the paper's vehicle
    assert cfg.window.phase == "hover" and cfg.window.last_s == 20.0
    assert cfg.report.out == root / "reports" / "campaign.html"
    assert cfg.campaign.name.startswith("simulated campaign")


def test_sample_pipeline_says_to_calibrate_first() -> None:
    """As bundled, the campaign has bench data but no records yet: the error says what to run."""
    with pytest.raises(
        ConfigError, match=r"vehicles\[0\]\.calibration: .*quad1\.json does not exist; fit it with"
    ):
        load_pipeline(SAMPLE_CAMPAIGN / "pipelines" / "campaign.toml")
    assert len(load_pipeline(SAMPLE_CAMPAIGN / "pipelines" / "campaign.toml", check_files=False).flights) == 4


def test_pipeline_toml_writes_what_the_model_accepts(tmp_path: Path) -> None:
    text = pipeline_toml(
        name="c",
        system=SystemParams(payload_mass_kg=0.9).to_dict(),
        vehicles=[("quad1", "q1.json")],
        flights=[
            {
                "name": "rot_b30",
                "mode": "rotating",
                "beta_deg": 30,
                "logs": {"quad1": ["a.ulg"], "shared": ["m.bag"]},
            }
        ],
        last_s=15,
        report="r.html",
    )
    path = write(tmp_path / "p.toml", text)
    cfg = load_pipeline(path, check_files=False)
    assert cfg.params.payload_mass_kg == 0.9 and cfg.window.last_s == 15
    assert cfg.flights[0].logs == {"quad1": [tmp_path / "a.ulg"], "shared": [tmp_path / "m.bag"]}


def _pipeline(tmp_path: Path, flights: str, vehicles: str = '[[vehicles]]\nname = "quad1"\n') -> Path:
    (tmp_path / "a.ulg").write_bytes(b"x")
    return write(tmp_path / "p.toml", f'[campaign]\nname = "c"\n{vehicles}{flights}')


BAD_PIPELINES: dict[str, tuple[str, tuple[str, ...]]] = {
    "unknown-key": (
        '[[flights]]\nname = "f"\nmode = "static"\nlogs = { quad1 = ["a.ulg"] }\nofsets = {}\n',
        ("unknown key flights[0].ofsets", "did you mean 'offsets'?"),
    ),
    "wrong-type": (
        '[[flights]]\nname = "f"\nmode = "static"\nbeta_deg = "sixty"\nlogs = { quad1 = ["a.ulg"] }\n',
        ("flights[0].beta_deg is 'sixty'", "a number"),
    ),
    "out-of-range": (
        '[[flights]]\nname = "f"\nmode = "static"\nbeta_deg = 95\nlogs = { quad1 = ["a.ulg"] }\n',
        ("flights[0].beta_deg is 95", "less than 90"),
    ),
    "mode": (
        '[[flights]]\nname = "f"\nmode = "spinning"\nlogs = { quad1 = ["a.ulg"] }\n',
        ("flights[0].mode is 'spinning'", "'static' or 'rotating'"),
    ),
    "missing-log": (
        '[[flights]]\nname = "f"\nmode = "static"\nlogs = { quad1 = ["a.ulg"] }\n'
        '[[flights]]\nname = "g"\nmode = "static"\nlogs = { quad1 = ["a.ulg", "b.ulg"] }\n',
        ("flights[1].logs.quad1[1]", "b.ulg does not exist"),
    ),
    "unknown-vehicle": (
        '[[flights]]\nname = "f"\nmode = "static"\nlogs = { quad2 = ["a.ulg"] }\n',
        ("flights[0].logs.quad2 names no vehicle", "quad1, shared"),
    ),
    "offset-of-no-log": (
        '[[flights]]\nname = "f"\nmode = "static"\nlogs = { quad1 = ["a.ulg"] }\noffsets = { "b.bag" = 1.5 }\n',
        ('flights[0].offsets."b.bag" names no log', "a.ulg"),
    ),
    "same-name": (
        '[[flights]]\nname = "f"\nmode = "static"\nlogs = { quad1 = ["a.ulg"] }\n'
        '[[flights]]\nname = "f"\nmode = "rotating"\nlogs = { quad1 = ["a.ulg"] }\n',
        ("flights[1].name is 'f' again",),
    ),
    "no-flights": ("", ("no [[flights]] entries; add at least one",)),
    "log-not-a-path": (
        '[[flights]]\nname = "f"\nmode = "static"\nlogs = { quad1 = [3] }\n',
        ("flights[0].logs.quad1[0] is 3", "a path"),
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_PIPELINES))
def test_bad_pipelines_name_file_and_key(tmp_path: Path, case: str) -> None:
    flights, must = BAD_PIPELINES[case]
    path = _pipeline(tmp_path, flights)
    with pytest.raises(ConfigError) as info:
        load_pipeline(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and message.endswith(".") and "\n" not in message
    for text in must:
        assert text in message, (text, message)


def test_missing_calibration_names_the_vehicle(tmp_path: Path) -> None:
    path = _pipeline(
        tmp_path,
        '[[flights]]\nname = "f"\nmode = "static"\nlogs = { quad1 = "a.ulg" }\n',
        vehicles='[[vehicles]]\nname = "quad1"\ncalibration = "cal/quad1.json"\n',
    )
    with pytest.raises(
        ConfigError, match=r"p\.toml: vehicles\[0\]\.calibration: .*cal/quad1\.json does not exist"
    ):
        load_pipeline(path)
    (tmp_path / "cal").mkdir()
    (tmp_path / "cal" / "quad1.json").write_text("{}")
    cfg = load_pipeline(path)
    assert cfg.flights[0].logs["quad1"] == [(tmp_path / "a.ulg").resolve()]  # one path without brackets
    assert cfg.vehicle("quad1").calibration == (tmp_path / "cal" / "quad1.json").resolve()
    with pytest.raises(ConfigError, match="no vehicle 'quad9'; its vehicles: quad1"):
        cfg.vehicle("quad9")


def test_flight_tags_and_offsets(tmp_path: Path) -> None:
    path = _pipeline(
        tmp_path,
        '[[flights]]\nname = "f"\nmode = "rotating"\nbeta_deg = 60\nlogs = { quad1 = ["a.ulg"] }\n'
        'tags = { pilot = "anna", battery = 3 }\noffsets = { "a.ulg" = -0.25 }\n',
    )
    flight = load_pipeline(path).flights[0]
    assert flight.tags == {"pilot": "anna", "battery": "3"}
    assert flight.offsets == {"a.ulg": -0.25}


def test_simulate_campaign_writes_a_pipeline_with_its_system(tmp_path: Path) -> None:
    params = write(tmp_path / "p.toml", "[system]\npayload_mass_kg = 0.8\nrotors = 6\n")
    out = tmp_path / "camp"
    res = runner.invoke(
        app,
        ["simulate-campaign", "--betas", "45", "--duration-hover", "1", "--no-mocap", "--format", "bag",
         "--params", str(params), "--payload-mass", "0.7", "--out", str(out), "--json"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    index = json.loads(res.stdout)
    assert index["format"] == "ros1"
    pipeline = Path(index["pipeline"])
    # the records do not exist until the user calibrates: that is the one thing missing
    with pytest.raises(ConfigError, match=r"vehicles\[0\]\.calibration"):
        load_pipeline(pipeline)
    cfg = load_pipeline(pipeline, check_files=False)
    assert cfg.params == SystemParams(payload_mass_kg=0.7, rotors=6)  # the flag beat the file
    assert [(f.name, f.mode) for f in cfg.flights] == [("static_b45", "static"), ("rot_b45", "rotating")]
    for flight in cfg.flights:
        assert [p.suffix for v in flight.vehicles for p in flight.logs[v]] == [".bag", ".bag"]
        assert all(p.exists() for paths in flight.logs.values() for p in paths)
    omega = next(f["omega_rad_s"] for f in index["flights"] if f["mode"] == "rotating")
    assert omega == pytest.approx(
        math.sqrt(0.7 * G / (2 * 0.7 * 1.0 * math.cos(math.radians(45.0)))), rel=1e-9
    )


def test_bundled_pipeline_is_the_sample_campaign_with_the_bundled_records() -> None:
    from rotequil_logs.sim.sample import bundled_pipeline_toml

    path = REPO / "pipelines" / "demo.toml"
    assert path.read_text(encoding="utf-8") == bundled_pipeline_toml(
        REPO / "sample_data", REPO / "pipelines", REPO / "calibration"
    ), "regenerate with python -m rotequil_logs.sim.sample sample_data"
    bundled = load_pipeline(path)  # every log and record exists
    sample = load_pipeline(SAMPLE_CAMPAIGN / "pipelines" / "campaign.toml", check_files=False)
    assert bundled.flights == sample.flights
    assert [v.calibration for v in bundled.vehicles] == [
        (REPO / "calibration" / f"{v}.json").resolve() for v in ("quad1", "quad2")
    ]
