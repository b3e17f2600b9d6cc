"""The console's browser tests: Debian's chromium driven by playwright (pip) through its executable_path.

`make test` installs chromium with apt-get when /usr/bin/chromium is missing (`make browser`); when it could not
be installed, these tests are skipped, saying so. Each page records its console errors, uncaught exceptions and
every request it makes; requests to anything but 127.0.0.1 are refused and recorded. Screenshots go to
test-artifacts/browser/.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from urllib.parse import urlsplit

import pytest
from playwright.sync_api import Browser, Page, Route, sync_playwright

CHROMIUM = FilePath("/usr/bin/chromium")
# What works here as root, headless, and keeps the browser from calling home (updates, sync, QUIC probes).
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ARTIFACTS = FilePath(__file__).resolve().parents[2] / "test-artifacts" / "browser"
VIEWPORT = {"width": 1500, "height": 950}


# Per module, not per session: while playwright's sync API is open, its event loop counts as running in this
# thread, and a later test's asyncio.run() would refuse to start.
@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    if not CHROMIUM.exists():
        pytest.skip(
            f"no browser: {CHROMIUM} is missing and could not be installed (`make browser` runs "
            "`apt-get install -y chromium` as root); the console's browser tests are skipped"
        )
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        try:
            yield launched
        finally:
            launched.close()


@dataclass
class WatchedPage:
    """A page and what it did: console errors, uncaught exceptions, requests (and those refused)."""

    page: Page
    errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)

    def screenshot(self, name: str) -> FilePath:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        path = ARTIFACTS / f"{name}.png"
        self.page.screenshot(path=str(path))
        return path


@contextlib.contextmanager
def watched_page(browser: Browser) -> Iterator[WatchedPage]:
    """A fresh browser context (its own storage) and page; only 127.0.0.1 is let through."""
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    watched = WatchedPage(page)

    def route(request_route: Route) -> None:
        url = request_route.request.url
        watched.requests.append(url)
        if urlsplit(url).hostname == "127.0.0.1":
            request_route.continue_()
        else:
            watched.refused.append(url)
            request_route.abort()

    page.route("**/*", route)
    page.on("console", lambda message: message.type == "error" and watched.errors.append(message.text))
    page.on("pageerror", lambda error: watched.errors.append(f"uncaught: {error}"))
    try:
        yield watched
    finally:
        context.close()
