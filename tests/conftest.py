"""Shared fixtures: where the third-party logs are, and the CI rule for them."""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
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


CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@dataclass
class OpenedPage:
    """A page opened in headless Chromium, with what its console said."""

    page: Any
    errors: list[str]


@contextlib.contextmanager
def chromium() -> Iterator[Any]:
    """Debian's headless Chromium launched through playwright; closed on exit.

    Skips where Chromium or playwright is missing, except under ``CI=true``,
    where that is a failure (``.ci/run`` installs both).
    """
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        if os.environ.get("CI") == "true":
            pytest.fail("playwright is missing: .ci/run must install the test extra.")
        pytest.skip("playwright not installed")
    if not CHROMIUM.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{CHROMIUM} is missing: .ci/run must install Debian's chromium.")
        pytest.skip(f"{CHROMIUM} not installed (apt-get install chromium)")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@pytest.fixture
def open_in_chromium() -> Iterator[Callable[[Path], OpenedPage]]:
    """Open local HTML files in Debian's headless Chromium (playwright); collects console errors.

    Skips where Chromium or playwright is missing, except under ``CI=true``,
    where that is a failure (``.ci/run`` installs both).
    """
    with chromium() as browser:

        def opener(path: Path) -> OpenedPage:
            page = browser.new_page()
            errors: list[str] = []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(path.resolve().as_uri())
            return OpenedPage(page, errors)

        yield opener


def compiled_module() -> Any:
    """The compiled inner loops (``_rotequil_speedups``, built from ``csrc/`` at install).

    Skips where they were not built (no C compiler at install: their numpy
    versions run and are tested), except under ``CI=true``, where that is a
    failure (``.ci/run`` installs a compiler and builds them).
    """
    import importlib

    try:
        return importlib.import_module("_rotequil_speedups")
    except ImportError:
        if os.environ.get("CI") == "true":
            pytest.fail("_rotequil_speedups is not built: .ci/run's pip install needs a C compiler (gcc).")
        pytest.skip(
            "the compiled loops were not built (no C compiler at install); their numpy versions are tested"
        )


@pytest.fixture(params=["compiled", "numpy"])
def kernel(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Run the test with the compiled inner loops, then with their numpy versions (the reference)."""
    import rotequil_logs.ingest.fast._compiled as compiled

    name: str = request.param
    monkeypatch.setattr(compiled, "speedups", compiled_module() if name == "compiled" else None)
    return name
