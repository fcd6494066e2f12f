"""What the console's browser tests share (tests/test_console.py, tests/test_console_replay.py):
Debian's chromium under Playwright with software WebGL, the console's address as the CLI logs
it, and plain HTTP requests that return the status code rather than raise on an error."""

import re
import shutil
import time
import urllib.error
import urllib.request

import pytest

CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]   # WebGL without a GPU
PAGE_TIMEOUT_MS = 30_000
MOVED_RAD = 0.1
HTTP_TIMEOUT_S = 10
POLL_S = 0.05
CONSOLE_URL = re.compile(r"rmdb console: (http://\S+)\?token=(\S+)")


def playwright_and_chromium():
    """(playwright.sync_api, chromium's path); the test is skipped where either is missing."""
    sync_api = pytest.importorskip("playwright.sync_api")
    chromium = shutil.which("chromium")
    if not chromium:
        pytest.skip("chromium is not installed (.ci/run installs it)")
    return sync_api, chromium


def launch_chromium(playwright, chromium: str):
    return playwright.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)


def console_url(read_log, timeout_s: float, alive=lambda: True) -> tuple[str, str]:
    """(base URL, token) from the 'rmdb console: URL?token=T' line of a log, polled until
    `timeout_s` or until `alive()` says the process logging it has exited."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and alive():
        found = CONSOLE_URL.search(read_log())
        if found:
            return found.group(1), found.group(2)
        time.sleep(POLL_S)
    found = CONSOLE_URL.search(read_log())
    assert found, read_log()
    return found.group(1), found.group(2)


def http_status(url, data=None, headers=None) -> tuple[int, bytes]:
    """(status code, body) of a GET, or a POST of `data`; an HTTP error is a code, not a raise."""
    req = urllib.request.Request(url, data=data, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=HTTP_TIMEOUT_S) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read()
