"""Every minimised crash the fuzzer ever found (``tests/data/regressions/``) is read without a crash."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.fuzz.harness import run_cases

REGRESSIONS = Path(__file__).resolve().parents[1] / "data" / "regressions"
FILES = (
    sorted(p for p in REGRESSIONS.iterdir() if not p.name.endswith(".txt")) if REGRESSIONS.is_dir() else []
)


@pytest.fixture(scope="module")
def outcomes() -> dict[str, dict[str, object]]:
    cases = [
        {"id": p.name, "kind": "csv" if p.name.startswith("csv-") else "log", "path": str(p)} for p in FILES
    ]
    return {r["id"]: r for r in run_cases(cases)} if cases else {}


def test_the_regression_corpus_exists() -> None:
    assert FILES, "tests/data/regressions/ holds the minimised crashes of the fuzzer"


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_regression_reads_without_crash(path: Path, outcomes: dict[str, dict[str, object]]) -> None:
    r = outcomes[path.name]
    assert r["outcome"] in ("ok", "error"), r
    note = path.parent / (path.name + ".txt")
    assert note.is_file(), "each regression file has a note saying what it found"
