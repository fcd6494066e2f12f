"""The web operator console against a real daemon (mock driver, real clock), in a real browser:
Playwright driving Debian's chromium headless. The robot renders, a click plays a gesture whose
joints move on the stream, stop holds, and nothing is served without the token."""

import json
import time

import numpy as np
import pytest

from conftest import RealDaemon, write_config
from console_page import (MOVED_RAD, PAGE_TIMEOUT_MS, console_url, http_status, launch_chromium,
                          playwright_and_chromium)
from rmdb_runtime.daemon.console import CONSOLE_COMMANDS, parse_listen, token_matches
from rmdb_runtime.errors import ConfigError

pytestmark = [pytest.mark.services, pytest.mark.realclock]


# ---- no browser ----------------------------------------------------------------------------
def test_listen_is_loopback_only_unless_allowed():
    assert parse_listen("127.0.0.1:8765", False) == ("127.0.0.1", 8765)
    assert parse_listen("[::1]:0", False) == ("::1", 0)
    assert parse_listen("localhost:0", False) == ("localhost", 0)
    with pytest.raises(ConfigError, match="console.listen: 0.0.0.0 is not a loopback address"):
        parse_listen("0.0.0.0:8765", False)
    assert parse_listen("0.0.0.0:8765", True) == ("0.0.0.0", 8765)
    with pytest.raises(ConfigError, match="console.listen: expected host:port"):
        parse_listen("127.0.0.1", False)
    with pytest.raises(ConfigError, match="expected host:port"):
        parse_listen("127.0.0.1:70000", False)


def test_token_comparison_needs_the_exact_token():
    assert token_matches("abc", "abc")
    assert not token_matches("abd", "abc") and not token_matches("", "abc") and not token_matches(None, "abc")


def test_the_console_offers_no_command_the_socket_lacks_and_not_shutdown():
    from types import SimpleNamespace

    from rmdb_runtime.daemon.console import REPLAY_COMMANDS
    from rmdb_runtime.daemon.handlers import make_handlers

    # the table's names only: no Runtime (the watch handler binds the stream when it is made)
    assert CONSOLE_COMMANDS <= set(make_handlers(SimpleNamespace(stream=None)))
    assert REPLAY_COMMANDS <= CONSOLE_COMMANDS   # a replay answers a few itself, refuses the rest
    assert "shutdown" not in CONSOLE_COMMANDS and "watch" not in CONSOLE_COMMANDS


# ---- a real daemon and a real browser ------------------------------------------------------
@pytest.fixture(scope="module")
def console_daemon(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("console")
    # no idle rules: the robot moves only when the test says so
    cfg = write_config(tmp, **{"console.listen": "127.0.0.1:0", "rules.idle_s": 3600.0})
    d = RealDaemon(cfg, tmp)
    try:
        d.base_url, d.token = console_url(d.log, timeout_s=10)
        yield d
    finally:
        d.kill()


@pytest.fixture(scope="module")
def browser():
    sync_api, chromium = playwright_and_chromium()
    with sync_api.sync_playwright() as p:
        b = launch_chromium(p, chromium)
        yield b
        b.close()


@pytest.fixture(scope="module")
def page(browser, console_daemon):
    """One page for the module's browser tests (a page load is seconds of software WebGL)."""
    context = browser.new_context(viewport={"width": 1024, "height": 640})
    pg = context.new_page()
    errors = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(f"{console_daemon.base_url}?token={console_daemon.token}")
    pg.wait_for_function("window.rmdb && rmdb.robotLoaded && rmdb.gesturesLoaded && rmdb.jointsReceived > 3",
                         timeout=PAGE_TIMEOUT_MS)
    yield pg
    context.close()
    assert not errors, errors


def test_every_route_refuses_a_request_without_the_token(console_daemon, browser):
    base, token = console_daemon.base_url, console_daemon.token
    stop = json.dumps({"cmd": "stop"}).encode()
    for path in ("", "static/console.js", "robot.urdf", "ws"):
        assert http_status(base + path)[0] == 401, path
        assert http_status(f"{base}{path}?token={token[:-1]}x")[0] == 401, path
    assert http_status(base + "api/command", stop, {"Content-Type": "application/json"})[0] == 401
    # the page's cookie opens page and static GETs only: a command needs the token itself
    assert http_status(base + "api/command", stop, {"Cookie": f"rmdb_console={token}"})[0] == 401
    assert http_status(base + "static/console.js", headers={"Cookie": f"rmdb_console={token}"})[0] == 200
    assert console_daemon.status()["executor"]["holding"] is False   # none of those stops reached it
    context = browser.new_context()
    response = context.new_page().goto(base)
    assert response.status == 401 and "token is required" in response.text()
    context.close()


def test_commands_take_the_control_sockets_path_and_refusals(console_daemon):
    base, headers = console_daemon.base_url, {"X-RMDB-Token": console_daemon.token}

    def post(body):
        code, text = http_status(base + "api/command", json.dumps(body).encode(), headers)
        return code, json.loads(text)

    code, reply = post({"cmd": "gesture", "args": {"name": "NO_SUCH_GESTURE"}})
    socket_reply = console_daemon.request("gesture", {"name": "NO_SUCH_GESTURE"})
    # refused on the socket, refused here: a 4xx, with the socket's error naming the gesture
    assert code == 400 and reply["ok"] is False and reply["error"] == socket_reply["error"]
    assert "'NO_SUCH_GESTURE'" in reply["error"]["message"]
    code, reply = post({"cmd": "gesture", "args": {"name": "YES", "params": {"repeats": "lots"}}})
    assert code == 400 and reply["error"]["code"] == console_daemon.request(
        "gesture", {"name": "YES", "params": {"repeats": "lots"}})["error"]["code"]
    code, reply = post({"cmd": "shutdown"})
    assert code == 403 and reply["error"]["code"] == "not_allowed"
    code, reply = post({"cmd": "ping"})
    assert reply["ok"] and reply["result"]["pid"] == console_daemon.proc.pid
    console_daemon.alive(window_s=0.5)


def _socket_line(sock_path, line: bytes) -> dict:
    """One raw request line over the control socket -> its reply (the envelope as sent)."""
    import socket

    with socket.socket(socket.AF_UNIX) as s:
        s.settimeout(5.0)
        s.connect(str(sock_path))
        s.sendall(line + b"\n")
        reply = b""
        while not reply.endswith(b"\n"):
            chunk = s.recv(65536)
            assert chunk, "the daemon closed the connection without a reply"
            reply += chunk
    return json.loads(reply)


@pytest.mark.parametrize("body, key", [
    ({"cmd": "gesture", "args": {"name": "BYEBYE", "speed": 0}}, "speed"),     # a param beside params
    ({"cmd": "hear", "args": {"sentence": "hi", "at": [0, 1]}}, "at"),         # speaker_at misnamed
    ({"cmd": "gesture", "args": {"name": "BYEBYE"}, "extra": 1}, "extra"),     # a stray top-level key
    ({"cmd": "status", "args": {"verbose": True}}, "verbose"),                 # a command taking none
])
def test_an_unknown_argument_is_refused_naming_it_on_the_console_and_the_socket(console_daemon, body, key):
    base, headers = console_daemon.base_url, {"X-RMDB-Token": console_daemon.token}
    line = json.dumps(body).encode()
    code, text = http_status(base + "api/command", line, headers)
    reply = json.loads(text)
    socket_reply = _socket_line(console_daemon.sock, line)
    assert code == 400 and reply["ok"] is False and reply["error"]["code"] == "bad_params", reply
    assert f"'{key}' is not an argument of {body['cmd']}" in reply["error"]["message"]
    assert reply["error"] == socket_reply["error"]   # one validation for both
    if body["cmd"] == "gesture":   # the arguments it takes are listed
        assert "it takes: layer, name, params, wait" in reply["error"]["message"]
    console_daemon.alive(window_s=0.3)


def test_a_body_that_is_not_a_request_object_is_a_400_and_an_oversized_one_a_json_413(console_daemon):
    base, headers = console_daemon.base_url, {"X-RMDB-Token": console_daemon.token}
    code, text = http_status(base + "api/command", b"[1, 2, 3]", headers)
    reply = json.loads(text)
    assert code == 400 and reply["error"]["code"] == "bad_request", reply
    assert "must be a JSON object" in reply["error"]["message"]
    code, text = http_status(base + "api/command", b'{"cmd": 5}', headers)
    assert code == 400 and json.loads(text)["error"]["code"] == "bad_request"
    big = json.dumps({"cmd": "say", "args": {"sentence": "x" * 70_000}}).encode()   # over 64 KiB
    code, text = http_status(base + "api/command", big, headers)
    reply = json.loads(text)   # JSON, as the socket answers, not aiohttp's plain text
    assert code == 413 and reply["ok"] is False and reply["error"]["code"] == "too_long", reply
    console_daemon.alive(window_s=0.3)


def test_the_robot_model_renders(page, tmp_path):
    shot = tmp_path / "console.png"
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 10_000
    # the WebGL canvas' own pixels, read in the task that renders them, sampled on a grid
    pixels = np.array(page.evaluate("""() => {
        rmdb.renderNow();
        const c = document.getElementById('robot3d'), g = document.createElement('canvas');
        g.width = 160; g.height = 120;
        const ctx = g.getContext('2d'); ctx.drawImage(c, 0, 0, g.width, g.height);
        return Array.from(ctx.getImageData(0, 0, g.width, g.height).data);
    }"""), dtype=np.uint8).reshape(120, 160, 4)[..., :3].astype(int)
    background = np.array([0x30, 0x34, 0x3c])
    robot_px = np.abs(pixels - background).sum(axis=2) > 60
    assert robot_px.mean() > 0.05, f"only {robot_px.mean():.1%} of the canvas differs from the background"
    # coloured arms (URDF materials): blue left arm and red right arm are both on screen
    assert ((pixels[..., 2] - pixels[..., 0]) > 60).sum() > 20 and ((pixels[..., 0] - pixels[..., 2]) > 60).sum() > 20
    assert page.evaluate("rmdb.urdfJoints.length") == 26


def _commanded(page, name):
    return page.evaluate(f"rmdb.commanded[rmdb.names.indexOf('{name}')]")


def test_a_clicked_gesture_moves_the_streamed_joints_and_stop_holds(page, console_daemon):
    console_daemon.request("resume")
    page.select_option("#gesture", "BYEBYE")
    start = _commanded(page, "shoulder_pitch_l")
    page.click("#play", no_wait_after=True, force=True)
    page.wait_for_function(f"Math.abs(rmdb.commanded[rmdb.names.indexOf('shoulder_pitch_l')] - {start}) > {MOVED_RAD}",
                           timeout=10_000)
    # the 3D model shows what was streamed
    shown, streamed = page.evaluate("[rmdb.modelAngle('shoulder_pitch_l'), "
                                    "rmdb.commanded[rmdb.names.indexOf('shoulder_pitch_l')]]")
    assert shown == pytest.approx(streamed, abs=1e-9)
    page.click("#stop", no_wait_after=True, force=True)
    page.wait_for_function("rmdb.holding === true", timeout=5_000)
    held = page.evaluate("rmdb.commanded.slice()")
    n = page.evaluate("rmdb.jointsReceived")
    page.wait_for_function(f"rmdb.jointsReceived > {n} + 10", timeout=5_000)
    assert np.allclose(page.evaluate("rmdb.commanded.slice()"), held)   # nothing moves while held
    assert page.is_visible("#hold")
    assert console_daemon.status()["executor"]["holding"] is True
    console_daemon.request("resume")


def test_the_page_shows_the_refusal_of_a_gesture_the_daemon_does_not_know(page, console_daemon):
    """A gesture list gone stale (the database reloaded without it): the play button's request
    is refused with a 4xx and the page shows the socket's error, naming the gesture."""
    page.evaluate("""() => { const o = document.createElement('option');
                             o.value = o.textContent = 'GONE_GESTURE'; $gesture.appendChild(o); }"""
                  .replace("$gesture", "document.getElementById('gesture')"))
    page.select_option("#gesture", "GONE_GESTURE")
    n = page.evaluate("rmdb.replies.length")
    page.click("#play", no_wait_after=True, force=True)
    page.wait_for_function(f"rmdb.replies.length > {n}", timeout=5_000)
    assert "bad_params: unknown gesture 'GONE_GESTURE'" in page.inner_text("#reply")
    assert "bad" in page.get_attribute("#reply", "class").split()
    console_daemon.alive(window_s=0.5)


def test_the_page_renders_only_new_states_at_most_at_the_stream_rate_and_nothing_while_hidden(page, console_daemon):
    """No free-running requestAnimationFrame loop: a robot at rest costs no frames, a moving one
    at most the stream's 30 Hz, a hidden tab none (and one frame when shown again)."""
    console_daemon.request("stop")                    # at rest: the stream still flows, unchanged
    page.wait_for_function("rmdb.holding === true", timeout=5_000)
    time.sleep(0.5)
    frames, received = page.evaluate("[rmdb.frames, rmdb.jointsReceived]")
    time.sleep(1.0)
    assert page.evaluate("rmdb.jointsReceived") > received + 10          # states arrived...
    assert page.evaluate("rmdb.frames") == frames                        # ...the same: no frame
    console_daemon.request("resume")
    assert console_daemon.request("gesture", {"name": "BYEBYE"})["ok"]
    time.sleep(0.5)
    frames = page.evaluate("rmdb.frames")
    time.sleep(2.0)
    moving = page.evaluate("rmdb.frames") - frames
    assert 0 < moving <= 2.0 * 30 + 2, moving                           # at most the stream's rate
    cdp = page.context.new_cdp_session(page)                             # hide the tab (as minimised)
    cdp.send("Emulation.setFocusEmulationEnabled", {"enabled": False})
    page.evaluate("""() => { Object.defineProperty(document, 'hidden', {value: true, configurable: true});
                              document.dispatchEvent(new Event('visibilitychange')); }""")
    frames = page.evaluate("rmdb.frames")
    assert console_daemon.request("gesture", {"name": "BYEBYE"})["ok"]
    time.sleep(1.0)
    assert page.evaluate("rmdb.frames") == frames                        # hidden: nothing rendered
    page.evaluate("""() => { Object.defineProperty(document, 'hidden', {value: false, configurable: true});
                              document.dispatchEvent(new Event('visibilitychange')); }""")
    page.wait_for_function(f"rmdb.frames > {frames}", timeout=5_000)    # shown again: it catches up
    cdp.detach()
    console_daemon.request("stop")
    console_daemon.request("resume")


def test_metrics_are_served_in_the_prometheus_text_format_with_the_token(console_daemon):
    from prometheus_client.parser import text_string_to_metric_families

    base, token = console_daemon.base_url, console_daemon.token
    assert http_status(base + "metrics")[0] == 401
    code, body = http_status(base + "metrics", headers={"Authorization": f"Bearer {token}"})
    assert code == 200
    families = {f.name: f for f in text_string_to_metric_families(body.decode())}
    ticks = families["rmdb_executor_ticks"].samples[0].value
    assert ticks > 0 and "rmdb_executor_tick_lateness_seconds" in families
    code, again = http_status(f"{base}metrics?token={token}")
    later = {f.name: f for f in text_string_to_metric_families(again.decode())}
    assert later["rmdb_executor_ticks"].samples[0].value >= ticks
