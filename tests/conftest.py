"""Shared fixtures: where the third-party logs are, and the CI rule for them."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
REAL_LOGS = SHARED / "real_logs"


def _require_shared(path: Path) -> Path:
    if path.exists():
        return path
    if os.environ.get("CI") == "true":
        pytest.fail(f"{path} is missing: CI must run with ../shared beside the checkout.")
    pytest.skip(f"{path} not present (a user's clone without ../shared)")


@pytest.fixture(scope="session")
def real_logs() -> Path:
    """The directory of real third-party logs (../shared/real_logs)."""
    return _require_shared(REAL_LOGS)


@pytest.fixture(scope="session")
def facts(real_logs: Path) -> dict[str, Any]:
    """Reference facts computed with each format's own reader (facts.json)."""
    data: dict[str, Any] = json.loads((real_logs / "facts.json").read_text())
    return data


@pytest.fixture(scope="session")
def bench_csv_dir() -> Path:
    """Real bench-supply CSV layouts (../shared/bench_csv)."""
    return _require_shared(SHARED / "bench_csv")
