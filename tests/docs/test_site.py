"""The built docs site as a reader meets it: served over HTTP, opened in headless Chromium.

Runs against a site built beforehand (``sphinx-build -W -b html docs docs/_build/html``,
or the folder ``RIIMPII_DOCS_SITE`` names) and is skipped when there is none — unless
``RIIMPII_REQUIRE_SITE=1`` (CI, after the build), where a missing site or browser fails.

The browser is driven through the Chrome DevTools protocol over a pipe
(``--remote-debugging-pipe``: JSON messages separated by NUL bytes on file descriptors 3
and 4), which needs nothing beyond the standard library. For each page the test
collects every console error, uncaught exception, failed request and HTTP error
status, and asks the page whether each of its images decoded.
"""

from __future__ import annotations

import fcntl
import functools
import http.server
import itertools
import json
import os
import queue
import re
import shutil
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

REPOSITORY = Path(__file__).resolve().parents[2]
SITE = Path(os.environ.get("RIIMPII_DOCS_SITE", REPOSITORY / "docs" / "_build" / "html"))
REQUIRED = os.environ.get("RIIMPII_REQUIRE_SITE") == "1"
TUTORIALS = sorted(p.stem for p in (REPOSITORY / "docs" / "tutorials").glob("*.md")
                   if p.stem != "index")
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--remote-debugging-pipe")
PAGE_TIMEOUT = 60.0
"""Seconds a page may take to load and report its images."""

IMAGES_SCRIPT = """
(async () => {
  const images = Array.from(document.images);
  const decoded = await Promise.all(images.map(
    (image) => image.decode().then(() => true, () => false)));
  return {
    title: document.title,
    math: document.querySelectorAll("math").length,
    images: images.map((image, i) => ({src: image.currentSrc || image.src, decoded: decoded[i],
                                        width: image.naturalWidth})),
  };
})()
"""


def _unavailable(reason: str) -> None:
    if REQUIRED:
        pytest.fail(f"{reason} (RIIMPII_REQUIRE_SITE=1)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def site() -> Path:
    if not (SITE / "index.html").is_file():
        _unavailable(f"no built site at {SITE}: run sphinx-build -W -b html docs docs/_build/html")
    return SITE


@pytest.fixture(scope="module")
def server(site: Path) -> Iterator[str]:
    """The site served on a free loopback port, as ``python -m http.server`` would."""

    class QuietHandler(http.server.SimpleHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:
            pass

    httpd = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(QuietHandler, directory=str(site)))
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


class DevTools:
    """A headless Chromium driven through the DevTools protocol over a pipe."""

    def __init__(self, executable: str, profile: Path) -> None:
        to_browser, self._commands = os.pipe()
        self._replies, from_browser = os.pipe()

        def descriptors_3_and_4() -> None:  # in the child, before exec
            read = fcntl.fcntl(to_browser, fcntl.F_DUPFD, 100)
            write = fcntl.fcntl(from_browser, fcntl.F_DUPFD, 100)
            os.dup2(read, 3)
            os.dup2(write, 4)

        self.process = subprocess.Popen(
            [executable, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            pass_fds=(3, 4), preexec_fn=descriptors_3_and_4)
        os.close(to_browser)
        os.close(from_browser)
        self._ids = itertools.count(1)
        self._messages: queue.Queue[dict[str, Any]] = queue.Queue()
        self.events: list[dict[str, Any]] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        buffer = b""
        with os.fdopen(self._replies, "rb", buffering=0) as replies:
            while chunk := replies.read(65536):
                buffer += chunk
                *messages, buffer = buffer.split(b"\0")
                for message in messages:
                    self._messages.put(json.loads(message))

    def call(self, method: str, session: str | None = None, timeout: float = PAGE_TIMEOUT,
             **params: Any) -> dict[str, Any]:
        """Send one command and wait for its reply, keeping the events that arrive meanwhile."""
        number = next(self._ids)
        message = {"id": number, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._next(deadline, method)
            if reply.get("id") == number:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_for(self, event: str, deadline: float) -> None:
        while not any(e.get("method") == event for e in self.events):
            self.events.append(self._next(deadline, event))

    def _next(self, deadline: float, waiting_for: str) -> dict[str, Any]:
        try:
            return self._messages.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            raise TimeoutError(f"Chromium: no {waiting_for} within {PAGE_TIMEOUT:g} s") from None

    def close(self) -> None:
        try:
            self.call("Browser.close", timeout=10.0)
        except (OSError, RuntimeError, TimeoutError):
            pass
        try:
            self.process.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._commands)


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DevTools]:
    executable = shutil.which("chromium")
    if executable is None:
        _unavailable("no chromium on PATH (Debian: apt-get install -y chromium)")
    devtools = DevTools(executable, tmp_path_factory.mktemp("chromium-profile"))
    yield devtools
    devtools.close()


def open_page(browser: DevTools, url: str) -> tuple[dict[str, Any], list[str]]:
    """Load ``url`` in a fresh tab; return what the page reports and every error seen."""
    target = browser.call("Target.createTarget", url="about:blank")["targetId"]
    session = browser.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
    for domain in ("Runtime", "Log", "Network", "Page"):
        browser.call(f"{domain}.enable", session)
    browser.events.clear()
    browser.call("Page.navigate", session, url=url)
    browser.wait_for("Page.loadEventFired", time.monotonic() + PAGE_TIMEOUT)
    report = browser.call("Runtime.evaluate", session, expression=IMAGES_SCRIPT,
                          awaitPromise=True, returnByValue=True)["result"]["value"]
    errors = [error for event in browser.events
              if event.get("sessionId") == session and (error := _error(event))]
    browser.call("Target.closeTarget", targetId=target)
    return report, errors


def _error(event: dict[str, Any]) -> str | None:
    """A one-line description of an event that is an error, else None."""
    method, params = event.get("method"), event.get("params", {})
    if method == "Runtime.consoleAPICalled" and params["type"] in ("error", "assert"):
        text = " ".join(str(a.get("value", a.get("description", ""))) for a in params["args"])
        return f"console.{params['type']}: {text}"
    if method == "Runtime.exceptionThrown":
        details = params["exceptionDetails"]
        return f"uncaught: {details.get('exception', {}).get('description', details['text'])}"
    if method == "Log.entryAdded" and params["entry"]["level"] == "error":
        entry = params["entry"]
        return f"log: {entry['text']} {entry.get('url', '')}".strip()
    if method == "Network.loadingFailed" and not params.get("canceled"):
        return f"request failed: {params['errorText']} ({params.get('type', '')})"
    if method == "Network.responseReceived" and params["response"]["status"] >= 400:
        response = params["response"]
        return f"HTTP {response['status']}: {response['url']}"
    return None


MODEL_FORMULAS = (REPOSITORY / "docs" / "model.md").read_text(encoding="utf-8").count("\n$$\n") // 2
"""Display formulas of the model page's source: each must reach the browser as MathML."""


@pytest.mark.parametrize(("page", "needs"), [
    ("index.html", {}),
    ("tutorials/quickstart.html", {"images": 2}),
    ("tutorials/mission.html", {"images": 3}),
    ("tutorials/montecarlo.html", {"images": 1}),
    ("model.html", {"math": MODEL_FORMULAS}),
])
def test_page_loads_with_its_figures_and_no_console_error(
    browser: DevTools, server: str, page: str, needs: dict[str, int]
):
    report, errors = open_page(browser, f"{server}/{page}")
    assert not errors, f"{page}: {errors}"
    assert "riimpii" in report["title"], report["title"]
    broken = [image["src"] for image in report["images"] if not (image["decoded"] and image["width"])]
    assert not broken, f"{page}: images that did not load: {broken}"
    if "images" in needs:
        figures = [image for image in report["images"] if "/_images/" in image["src"]]
        assert len(figures) >= needs["images"], f"{page}: {len(figures)} figures"
    assert report["math"] >= needs.get("math", 0), f"{page}: {report['math']} MathML formulas"


@pytest.mark.parametrize("tutorial", TUTORIALS)
def test_every_tutorial_ran_during_the_build(site: Path, tutorial: str):
    """Each tutorial page holds its cells' outputs, and every figure it shows is in the site."""
    page = site / "tutorials" / f"{tutorial}.html"
    assert page.is_file(), f"{page} was not built"
    html = page.read_text(encoding="utf-8")
    assert 'class="cell_output' in html, f"{tutorial}: no cell outputs, so it did not run"
    for source in re.findall(r'<img[^>]+src="([^"]+)"', html):
        if not source.startswith(("http:", "https:", "data:")):
            assert (page.parent / source).resolve().is_file(), f"{tutorial}: missing {source}"
