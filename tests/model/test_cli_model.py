"""``rotequil-logs model``: JSON contract, table on stderr, plots, parameters, user errors."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from rotequil_logs.model import OMEGA_ROW_KEYS, ROW_KEYS, SystemParams, power_analysis

from ..conftest import OpenedPage

#: The example in the README's "Model" section (changelog.d/model-readme.md); this test runs it.
README_EXAMPLE = "rotequil-logs model --beta 30 --beta 45 --beta 60 --json"

runner = CliRunner()


def invoke(*args: str) -> Any:
    return runner.invoke(app, ["model", *args])


def run_json(*args: str) -> dict[str, Any]:
    result = invoke(*args, "--json")
    assert result.exit_code == 0, result.stderr
    doc: dict[str, Any] = json.loads(result.stdout)  # stdout holds the one document and nothing else
    return doc


def test_json_document_has_the_documented_keys() -> None:
    doc = run_json("--beta", "45")
    assert set(doc) >= {"system", "rows"}
    assert doc["system"] == SystemParams().to_dict()
    assert [list(r) for r in doc["rows"]] == [list(ROW_KEYS)]


def test_beta_60_row_matches_the_library() -> None:
    row = run_json("--beta", "60")["rows"][0]
    expected = power_analysis([60.0]).rows()[0]
    assert row == pytest.approx(expected, rel=1e-12)
    # and the paper's numbers (DESIGN.md) come out of the command too
    assert row["omega_star_rad_s"] == pytest.approx(2.90, abs=0.01)
    assert row["tangential_speed_m_s"] == pytest.approx(2.51, abs=0.01)
    assert row["saving_pct"] == pytest.approx(16.4, abs=0.2)


def test_beta_range_is_inclusive_of_stop() -> None:
    rows = run_json("--beta-range", "30:60:10")["rows"]
    assert [r["beta_deg"] for r in rows] == [30.0, 40.0, 50.0, 60.0]
    rows = run_json("--beta-range", "30:60:7")["rows"]
    assert [r["beta_deg"] for r in rows] == [30.0, 37.0, 44.0, 51.0, 58.0]
    rows = run_json("--beta-range", "30:60:7.5", "--beta", "30")["rows"]
    assert [r["beta_deg"] for r in rows] == [30.0, 37.5, 45.0, 52.5, 60.0]  # repeats dropped


def test_omega_adds_the_at_omega_keys() -> None:
    rows = run_json("--beta", "60", "--beta", "30", "--omega", "2.9")["rows"]
    assert [list(r) for r in rows] == [[*ROW_KEYS, *OMEGA_ROW_KEYS]] * 2
    expected = power_analysis([60.0, 30.0], omega_rad_s=2.9).rows()
    assert rows == [pytest.approx(e, rel=1e-12) for e in expected]


def test_table_goes_to_stderr_and_stdout_stays_clean() -> None:
    result = invoke("--beta", "60")
    assert result.exit_code == 0
    assert result.stdout == ""
    assert "16.4" in result.stderr and "2.900" in result.stderr
    with_json = invoke("--beta", "60", "--json")
    assert "16.4" in with_json.stderr
    json.loads(with_json.stdout)


def test_flags_and_params_file(tmp_path: Path) -> None:
    params = tmp_path / "params.toml"
    params.write_text("[system]\npayload_mass_kg = 1.2\nrotors = 6\n", encoding="utf-8")
    doc = run_json("--params", str(params), "--beta", "60")
    assert doc["system"]["payload_mass_kg"] == 1.2 and doc["system"]["rotors"] == 6
    assert doc["system"]["quad_mass_kg"] == 0.7  # default kept
    expected = power_analysis([60.0], params=SystemParams(payload_mass_kg=1.2, rotors=6)).rows()[0]
    assert doc["rows"][0] == pytest.approx(expected)
    # flags override the file
    doc = run_json("--params", str(params), "--payload-mass", "0.3", "--quad-mass", "1.5", "--beta", "60")
    assert (doc["system"]["payload_mass_kg"], doc["system"]["quad_mass_kg"], doc["system"]["rotors"]) == (
        0.3,
        1.5,
        6,
    )
    doc = run_json(
        "--tether-length",
        "2",
        "--rotor-radius",
        "0.2",
        "--rotors",
        "8",
        "--air-density",
        "1.0",
        "--beta",
        "45",
    )
    expected = power_analysis(
        [45.0], params=SystemParams(tether_length_m=2.0, rotor_radius_m=0.2, rotors=8, air_density_kg_m3=1.0)
    ).rows()[0]
    assert doc["rows"][0] == pytest.approx(expected)


def test_beyond_the_paper_options() -> None:
    doc = run_json("--beta", "60", "--glauert", "--drag-coeff", "0.2", "--temperature-c", "35")
    assert doc["model"] == {"induced": "glauert", "drag_coeff_kg_m": 0.2, "paper": False}
    assert doc["system"]["air_density_kg_m3"] == pytest.approx(101_325.0 / (287.05 * 308.15))
    p = SystemParams(air_density_kg_m3=doc["system"]["air_density_kg_m3"])
    expected = power_analysis([60.0], params=p, induced="glauert", drag_coeff_kg_m=0.2).rows()[0]
    assert doc["rows"][0] == pytest.approx(expected)
    assert run_json("--beta", "60")["model"]["paper"] is True


def test_plot_writes_two_embedded_plotly_figures(tmp_path: Path) -> None:
    out = tmp_path / "out.html"
    result = invoke("--beta-range", "30:60:10", "--plot", str(out))
    assert result.exit_code == 0, result.stderr
    page = out.read_text(encoding="utf-8")
    assert page.count('class="plotly-graph-div"') == 2
    assert page.count('type="application/json" data-figure=') == 2  # figures passed in as data
    assert page.count("* plotly.js v") == 1  # its banner: the library inlined once
    assert re.search(r"<script[^>]*\bsrc=", page) is None  # plotly.js embedded, not a CDN: works offline
    assert len(page) > 1_000_000
    # plotly writes its figure JSON with orjson (UTF-8) where installed, else json (\u escapes)
    unescaped = page.replace("\\u03b2", "β").replace("\\u00b0", "°").replace("\\u03c9", "ω")
    assert "β = 60°" in unescaped and "ω*" in unescaped
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.html"]  # no temp file left behind


def test_plot_into_a_missing_directory_is_a_user_error(tmp_path: Path) -> None:
    result = invoke("--beta", "45", "--plot", str(tmp_path / "nope" / "out.html"))
    assert result.exit_code == 2
    assert "does not exist" in result.stderr and "Traceback" not in result.stderr


def one_line_error(result: Any) -> str:
    assert result.exit_code == 2, (result.stdout, result.stderr)
    assert result.stdout == ""
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    line: str = lines[0]
    assert line.startswith("error: ")
    return line


def test_missing_beta_is_a_one_line_error() -> None:
    line = one_line_error(invoke("--json"))
    assert "--beta" in line and "--beta-range" in line


def test_beta_out_of_domain_is_a_one_line_error() -> None:
    line = one_line_error(invoke("--beta", "95"))
    assert "beta_deg" in line and "[0, 90)" in line and "95" in line
    line = one_line_error(invoke("--beta", "-5"))
    assert "got -5" in line


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--beta-range", "30-60"], "START:STOP:STEP"),
        (["--beta-range", "30:60:0"], "STEP must be a positive"),
        (["--beta-range", "60:30:5"], "STOP must not be below START"),
        (["--beta", "30", "--payload-mass", "-1"], "payload_mass_kg must be in (0, inf) kg; got -1"),
        (["--beta", "30", "--air-density", "0"], "air_density_kg_m3"),
        (["--beta", "30", "--rotors", "0"], "rotors"),
        (["--beta", "30", "--omega", "-1"], "omega_rad_s"),
        (["--beta", "30", "--air-density", "1.2", "--temperature-c", "20"], "not both"),
    ],
)
def test_bad_values_are_one_line_errors(args: list[str], match: str) -> None:
    assert match in one_line_error(invoke(*args))


def test_bad_params_files_are_one_line_errors(tmp_path: Path) -> None:
    assert "does not exist" in one_line_error(
        invoke("--beta", "30", "--params", str(tmp_path / "missing.toml"))
    )
    bad = tmp_path / "bad.toml"
    bad.write_text("[system\nquad_mass_kg = 1", encoding="utf-8")
    assert "not valid TOML" in one_line_error(invoke("--beta", "30", "--params", str(bad)))
    nosys = tmp_path / "nosys.toml"
    nosys.write_text("quad_mass_kg = 1.0\n", encoding="utf-8")
    assert "no [system] table" in one_line_error(invoke("--beta", "30", "--params", str(nosys)))
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[system]\nquad_mass = 1.0\n", encoding="utf-8")
    line = one_line_error(invoke("--beta", "30", "--params", str(unknown)))
    assert "unknown key system.quad_mass (did you mean 'quad_mass_kg'?)" in line and str(unknown) in line
    negative = tmp_path / "negative.toml"
    negative.write_text("[system]\nrotor_radius_m = -0.1\n", encoding="utf-8")
    line = one_line_error(invoke("--beta", "30", "--params", str(negative)))
    assert "rotor_radius_m" in line and str(negative) in line


def test_readme_example_runs() -> None:
    argv = shlex.split(README_EXAMPLE)
    assert argv[0] == "rotequil-logs"
    result = runner.invoke(app, argv[1:])
    assert result.exit_code == 0, result.stderr
    rows = json.loads(result.stdout)["rows"]
    assert [round(r["saving_pct"], 1) for r in rows] == [
        round(float(s), 1) for s in power_analysis([30.0, 45.0, 60.0]).saving_pct
    ]


def test_real_subprocess_json_and_help_stays_light() -> None:
    code = "from rotequil_logs.cli import main; main()"
    proc = subprocess.run(
        [sys.executable, "-c", code, "model", "--beta", "60", "--json"],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["rows"][0]["beta_deg"] == 60.0
    probe = (
        "import sys\n"
        "from rotequil_logs.cli import app\n"
        "try:\n"
        "    app(['model', '--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('plotly', 'scipy'))\n"
        "print('HEAVY', heavy)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=False, timeout=120
    )
    assert "--beta-range" in proc.stdout
    assert "HEAVY []" in proc.stdout, proc.stdout[-500:]


@pytest.mark.browser
def test_plot_page_renders_both_figures_in_chromium(
    tmp_path: Path, open_in_chromium: Callable[[Path], OpenedPage]
) -> None:
    out = tmp_path / "power.html"
    result = invoke("--beta-range", "30:60:15", "--plot", str(out))
    assert result.exit_code == 0, result.stderr
    opened = open_in_chromium(out)
    opened.page.wait_for_selector(".plotly-graph-div .main-svg", timeout=15_000)
    figures = opened.page.evaluate(
        "Array.from(document.querySelectorAll('.plotly-graph-div')).map(d => (d.data || []).length)"
    )
    assert len(figures) == 2
    assert all(n >= 2 for n in figures)  # static and rotating; one curve per beta
    assert opened.errors == []
