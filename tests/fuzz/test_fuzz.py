"""The fuzz harness in the normal test run: a bounded number of mutants per format, zero crashes.

``ROTEQUIL_FUZZ_CASES`` (default 40 per format) and ``ROTEQUIL_FUZZ_SEED``
(default fixed, so CI is reproducible) set the size; ``python -m tests.fuzz``
runs longer campaigns.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from rotequil_logs.ingest import READERS
from tests.fuzz.campaign import crash_report, run_campaign
from tests.fuzz.harness import crashes, run_cases
from tests.fuzz.mutate import mutate, records
from tests.fuzz.seeds import QUICK_MAX_BYTES, csv_seeds, log_seeds

CASES = int(os.environ.get("ROTEQUIL_FUZZ_CASES", "40"))
SEED = int(os.environ.get("ROTEQUIL_FUZZ_SEED", "20261217"))


def test_every_registered_reader_has_seeds(real_logs: Path) -> None:
    seeds = log_seeds(max_bytes=QUICK_MAX_BYTES)
    assert set(READERS) <= set(seeds)
    missing = [name for name in READERS if not seeds[name]]
    assert not missing, (
        f"no fuzz seed for {missing}: add a small log of that format to sample_data/ or ../shared"
    )
    assert csv_seeds()


def test_fuzz_campaign_has_no_crashes(tmp_path: Path, real_logs: Path, bench_csv_dir: Path) -> None:
    cases, results, changed = run_campaign(
        tmp_path, per_format=CASES, seed=SEED, max_seed_bytes=QUICK_MAX_BYTES
    )
    assert {c.fmt for c in cases} >= set(READERS) | {"csv"}
    assert not crashes(results), crash_report(cases, results)
    assert not changed, f"sources changed: {changed}"
    # the harness reads, it does not only refuse: most mutants still give a flight log
    assert sum(r["outcome"] == "ok" for r in results) > len(results) // 4


def test_the_harness_sees_a_crash(tmp_path: Path) -> None:
    """A case the worker cannot classify as ok or a RotequilError is reported, as is a hang."""
    bad = tmp_path / "x.json"
    bad.write_text("{}")
    results = run_cases(
        [
            {"id": "unknown-kind", "kind": "nonsense", "path": str(bad)},
            {"id": "missing", "kind": "log", "path": str(tmp_path / "missing.ulg")},
        ],
        timeout_s=5.0,
        workers=1,
    )
    assert results[0]["outcome"] == "crash" and results[0]["type"] == "ValueError"
    assert results[1]["outcome"] == "error"


@pytest.mark.parametrize("fmt", ["ulog", "dataflash", "tlog", "mcap", "csv"])
def test_mutations_are_seeded_and_find_records(fmt: str) -> None:
    import random

    seeds = {**log_seeds(max_bytes=QUICK_MAX_BYTES), "csv": csv_seeds()}[fmt]
    data = seeds[0].read_bytes()
    assert len(records(data, fmt)) > 4
    a = mutate(data, fmt, random.Random(5))
    b = mutate(data, fmt, random.Random(5))
    assert a == b and a[0] != data
