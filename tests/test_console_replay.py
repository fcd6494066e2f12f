"""`rmdb replay FILE --console HOST:PORT`: the web console served from a recording of a real
daemon session, without a daemon. In Debian's chromium (Playwright): the replayed joints move
the page's robot, the replayed utterance is in the transcript, and a gesture click is refused
(409, replay: no robot); the token is needed as for the live console."""

import asyncio
import json
import signal
import subprocess
import sys

import pytest

from conftest import REPO, stop_runtime, wait_ready, write_config
from console_page import (MOVED_RAD, PAGE_TIMEOUT_MS, console_url, http_status, launch_chromium,
                          playwright_and_chromium)


pytestmark = [pytest.mark.services, pytest.mark.realclock]

SENTENCE = "what is your name"
RECORD_S = 3.0


def _record_session(tmp_path):
    """A short real-clock daemon session recorded by the daemon itself (recording.path):
    a person arrives, BYEBYE plays, the person asks the robot's name."""
    from rmdb_runtime.config import load_config
    from rmdb_runtime.daemon.app import Runtime

    path = tmp_path / "session.mcap"
    cfg = write_config(tmp_path, **{"executor.planner": "thread", "executor.shutdown_ease_s": 0.1,
                                    "rules.idle_s": 3600.0, "recording.path": str(path),
                                    "recording.chunk_s": 0.5})

    async def main():
        rt = Runtime(load_config(cfg))
        task = asyncio.create_task(rt.run())
        await wait_ready(rt, task)
        await rt.person_at("amy", [0.5, 1.2, 1.5])
        await rt.gesture("BYEBYE")
        await asyncio.sleep(RECORD_S / 3)
        await rt.hear(SENTENCE, speaker="amy")
        await asyncio.sleep(RECORD_S * 2 / 3)
        await stop_runtime(rt, task)

    asyncio.run(main())
    return cfg, path


def test_a_replayed_session_drives_the_console_and_its_controls_are_refused(tmp_path):
    sync_api, chromium = playwright_and_chromium()
    cfg, session = _record_session(tmp_path)
    log = tmp_path / "replay.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "rmdb_runtime.cli", "--config", str(cfg), "replay",
                                 str(session), "--console", "127.0.0.1:0", "--speed", "1", "--wait-s", "60"],
                                cwd=REPO, stderr=err, stdout=subprocess.DEVNULL)
    try:
        with sync_api.sync_playwright() as p:
            # chromium starts while the CLI loads the config and the library
            browser = launch_chromium(p, chromium)
            base, token = console_url(log.read_text, timeout_s=60, alive=lambda: proc.poll() is None)
            # the token rules are the live console's
            assert http_status(base)[0] == 401 and http_status(base + "robot.urdf")[0] == 401
            headers = {"X-RMDB-Token": token}
            code, body = http_status(base + "api/command", json.dumps({"cmd": "stop"}).encode(), headers)
            assert code == 409 and json.loads(body)["error"]["message"].startswith("replay: no robot")
            code, body = http_status(base + "api/command", json.dumps({"cmd": "shutdown"}).encode(), headers)
            assert code == 403   # not a console command at all
            code, body = http_status(base + "api/command", json.dumps({"cmd": "ping"}).encode(), headers)
            assert code == 200 and json.loads(body)["result"]["started"] is False   # nobody watches yet
            page = browser.new_page(viewport={"width": 1024, "height": 640})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(f"{base}?token={token}")
            page.wait_for_function("window.rmdb && rmdb.robotLoaded && rmdb.gesturesLoaded",
                                   timeout=PAGE_TIMEOUT_MS)
            # the replayed joints move: the page's own record of shoulder_pitch_l's range
            page.wait_for_function(f"""() => {{
                const i = rmdb.names.indexOf('shoulder_pitch_l');
                if (i < 0 || !rmdb.commanded) return false;
                const v = rmdb.commanded[i];
                window.lo = Math.min(window.lo ?? v, v); window.hi = Math.max(window.hi ?? v, v);
                return window.hi - window.lo > {MOVED_RAD};
            }}""", timeout=PAGE_TIMEOUT_MS)
            shown, streamed = page.evaluate("[rmdb.modelAngle('shoulder_pitch_l'), "
                                            "rmdb.commanded[rmdb.names.indexOf('shoulder_pitch_l')]]")
            assert shown == pytest.approx(streamed, abs=1e-9)   # the 3D model shows what was replayed
            page.wait_for_function(f"document.getElementById('transcript').textContent.includes('{SENTENCE}')",
                                   timeout=PAGE_TIMEOUT_MS)
            assert "amy" in page.text_content("#transcript")
            assert page.evaluate("rmdb.counts.ticks > 0 && rmdb.counts.driver > 0")   # health panels fed
            # a gesture click is refused, and the page says why
            n = page.evaluate("rmdb.replies.length")
            page.select_option("#gesture", "BYEBYE")
            page.click("#play", no_wait_after=True, force=True)
            page.wait_for_function(f"rmdb.replies.length > {n}", timeout=10_000)
            reply = page.evaluate("rmdb.replies[rmdb.replies.length - 1]")
            assert reply["cmd"] == "gesture" and reply["reply"]["ok"] is False
            assert reply["reply"]["error"]["message"].startswith("replay: no robot")
            assert "replay: no robot" in page.text_content("#reply")
            browser.close()
        assert not errors, errors
        code, body = http_status(base + "api/command", json.dumps({"cmd": "ping"}).encode(), headers)
        assert json.loads(body)["result"]["started"] is True
    finally:
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=20)
    assert code == 0, log.read_text()
    summary = json.loads(log.read_text().strip().splitlines()[-1])
    assert summary["started"] and summary["refused"] >= 2
