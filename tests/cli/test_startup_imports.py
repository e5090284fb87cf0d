"""What commands import: ``info`` only its reader's library, a campaign no scipy.signal / scipy.stats.

Checked in fresh subprocesses (``sys.modules`` after the work), never by timing.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_data"

#: Libraries no `info` needs: analysis, store, report, cluster.
NOT_FOR_INFO = ("scipy", "pandas", "pyarrow", "duckdb", "plotly", "jinja2", "distributed", "rich.progress")
#: Each format's reading library; `info` on one format imports no other's.
READER_LIBS = {"ulog": "pyulog", "dataflash": "pymavlink", "mcap": "mcap", "ros1": "rosbags"}

_PROBE = """
import json, sys
from typer.testing import CliRunner
from rotequil_logs.cli import app
r = CliRunner().invoke(app, ["info", sys.argv[1], "--json"])
assert r.exit_code == 0, r.output
names = json.loads(sys.argv[2])
print(json.dumps(sorted(n for n in names if n in sys.modules)))
"""


def _imported(code: str, *args: str) -> list[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *sys.path])}
    out = subprocess.run(
        [sys.executable, "-c", code, *args], check=True, capture_output=True, text=True, env=env
    )
    found: list[str] = json.loads(out.stdout.strip().splitlines()[-1])
    return found


@pytest.mark.parametrize(
    ("fmt", "path"),
    [
        ("ulog", "campaign/logs/static_b45/static_b45_quad1.ulg"),
        ("dataflash", "formats/bin/static_b45_quad1.bin"),
        ("mcap", "formats/mcap/static_b45_quad1.mcap"),
        ("ros1", "formats/bag/static_b45_quad1.bag"),
    ],
)
def test_info_imports_only_its_reader(fmt: str, path: str) -> None:
    names = [*NOT_FOR_INFO, *READER_LIBS.values()]
    found = _imported(_PROBE, str(SAMPLES / path), json.dumps(names))
    expected = {READER_LIBS[fmt]} | ({"rosbags"} if fmt == "mcap" else set())  # MCAP's ROS 1 schemas
    assert set(found) <= expected and READER_LIBS[fmt] in found, found


def test_a_campaign_imports_no_scipy_signal_or_stats() -> None:
    """Flights (alignment, windows) and the campaign fits need neither: they import in 0.5-1.4 s here."""
    code = (
        "import json, sys\n"
        "from rotequil_logs.config import load_pipeline\n"
        "from rotequil_logs.pipeline import run_campaign\n"
        "from rotequil_logs.report.build import report_data_from_campaign\n"
        f"r = run_campaign(load_pipeline({str(ROOT / 'pipelines' / 'demo.toml')!r}))\n"
        "assert len(r.flights) == 8 and r.eta is not None\n"
        "report_data_from_campaign(r)\n"
        "print(json.dumps([m for m in ('scipy.signal', 'scipy.stats') if m in sys.modules]))\n"
    )
    assert _imported(code) == []
