"""Fixtures of the report tests: an offline headless Chromium that records every request."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import chromium


@dataclass
class OfflinePage:
    """A page opened offline, with its console errors and every request it tried."""

    page: Any
    errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)


@pytest.fixture
def open_offline() -> Iterator[Callable[[Path], OfflinePage]]:
    """Open a local HTML file in Debian's headless Chromium in an offline context.

    Every request other than the file itself is recorded and aborted. Skips
    where Chromium or playwright is missing, except under ``CI=true``.
    """
    with chromium() as browser:
        context = browser.new_context(offline=True, viewport={"width": 1300, "height": 900})

        def opener(path: Path) -> OfflinePage:
            page = context.new_page()
            opened = OfflinePage(page)
            uri = path.resolve().as_uri()

            def on_route(route: Any) -> None:
                url = route.request.url
                if url == uri:
                    route.continue_()
                else:
                    opened.requests.append(url)
                    route.abort()

            page.route("**/*", on_route)
            page.on("console", lambda m: opened.errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: opened.errors.append(str(e)))
            page.on("request", lambda r: None if r.url == uri else opened.requests.append(r.url))
            page.goto(uri)
            return opened

        yield opener
        context.close()
