"""testbed view in a real browser: Playwright driving Debian's chromium (headless), against a replayed lamp run
and a live run. Real servers, real zenoh sessions on loopback."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from runs.cli import main
from runs.view.replay import RADIO_LINE_S, Replay
from runs.view.server import ViewServer
from tests.test_live import ROOT, free_port, spec_file, stop

CHROMIUM = os.environ.get("TESTBED_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    assert Path(CHROMIUM).exists(), ("these tests need Debian's chromium (apt install chromium; make test installs "
                                     "it) or TESTBED_CHROMIUM set to a Chromium binary")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def lamp_folder(tmp_path_factory):
    """One recorded lamp run (generic radio: short) with trajectories at 5 Hz and its message log."""
    out = tmp_path_factory.mktemp("view") / "lamp"
    assert main(["run", str(ROOT / "runs/experiments/lamp_small.toml"), "--runs", "1", "--out", str(out),
                 "--set", "record.messages=true", "--set", "params.radio_profile=generic", "--quiet"]) == 0
    return out


def open_page(browser, url):
    page = browser.new_page(viewport={"width": 1100, "height": 700})
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_function("window.viewState !== null", timeout=15000)
    return page, errors


def seek(page, t_s):
    page.fill("#seek", str(t_s))
    page.dispatch_event("#seek", "input")
    page.wait_for_function(f"window.viewState.t_s === {t_s}", timeout=10000)
    return page.evaluate("window.viewState")


def test_a_replayed_lamp_run_shows_the_recorded_poses_and_seeking_moves_them(browser, lamp_folder):
    traj = pd.read_csv(lamp_folder / "trajectories/0000.csv.gz")
    server = ViewServer(Replay(lamp_folder, "0000"), live=False)
    try:
        page, errors = open_page(browser, server.url)
        seen = {}
        for t_s in (20.0, 60.2):
            state = seek(page, t_s)
            recorded = traj[traj.t_s == t_s].set_index("robot")
            assert len(state["robots"]) == 10 == len(recorded)
            for robot in state["robots"]:
                row = recorded.loc[robot["id"]]
                assert math.isclose(robot["x_m"], row.x_m, abs_tol=1e-9)
                assert math.isclose(robot["y_m"], row.y_m, abs_tol=1e-9)
                assert math.isclose(robot["heading_rad"], row.heading_rad, abs_tol=1e-9)
            seen[t_s] = [(r["x_m"], r["y_m"]) for r in state["robots"]]
        assert seen[20.0] != seen[60.2]  # seeking moved them
        # the pixels agree: robot 0's colour is drawn where its pose says
        colour = page.evaluate("""() => {
            const s = window.viewState, r = s.robots[0], c = document.getElementById('canvas');
            const d = c.getContext('2d').getImageData(window.viewPx(r.x_m), window.viewPy(r.y_m), 1, 1).data;
            return [d[0], d[1], d[2]];}""")
        assert colour == [0x1f, 0x77, 0xb4]
        page.click("#play")
        page.wait_for_function("window.viewState.t_s > 61", timeout=10000)  # play advances time
        assert not errors
    finally:
        server.close()


def test_radio_lines_appear_for_a_recorded_message_log(browser, lamp_folder):
    messages = pd.read_csv(lamp_folder / "messages/0000.csv.gz")
    received = messages[(messages.kind == "data") & (messages.fate == "received")]
    t_frame = round(float(received.t_s.iloc[len(received) // 2]) + 0.01, 2)
    quiet = messages[(messages.t_s > t_frame + 2 * RADIO_LINE_S)].t_s
    server = ViewServer(Replay(lamp_folder, "0000"), live=False)
    try:
        page, _ = open_page(browser, server.url)
        state = seek(page, t_frame)
        assert state["radio"] >= 1
        gaps = quiet.diff()  # a moment with no frame in the last RADIO_LINE_S: no lines
        t_quiet = round(float(quiet[gaps > RADIO_LINE_S + 0.05].iloc[0]) - 0.02, 2)
        assert seek(page, t_quiet)["radio"] == 0
        assert "received" in page.inner_text("#legend")
    finally:
        server.close()


def test_a_live_run_updates_as_ticks_advance_and_stops_when_it_ends(browser, tmp_path):
    spec = spec_file(tmp_path, duration=6.0, robots=2)
    spec.write_text(spec.read_text() + "messages = true\n")
    port = free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "runs.cli", "live", str(spec), "--out", str(tmp_path / "live"), "--mode", "realtime",
         "--factor", "2", "--listen", f"tcp/127.0.0.1:{free_port()}", "--view", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    try:
        url = None
        deadline = time.monotonic() + 60
        while url is None and time.monotonic() < deadline:
            line = process.stdout.readline()
            url = re.search(r"view at (http://\S+)", line)
        assert url, "no view URL printed"
        page, errors = open_page(browser, url.group(1))
        first = page.evaluate("window.viewState.t_s")
        page.wait_for_function(f"window.viewState.t_s > {first} + 1.0", timeout=30000)
        assert len(page.evaluate("window.viewState.robots")) == 2
        page.wait_for_function("window.viewEnded !== undefined", timeout=30000)
        assert page.evaluate("window.viewEnded.status") == "ok"
        assert "run ended: ok" in page.inner_text("#status")
        assert process.wait(timeout=30) == 0
        assert not errors
    finally:
        stop([process])


def test_a_missing_or_malformed_results_folder_is_a_one_line_error_and_exit_2(tmp_path, lamp_folder, capsys):
    assert main(["view", str(tmp_path / "nowhere"), "--run", "0000"]) == 2
    bad = tmp_path / "bad"
    shutil.copytree(lamp_folder, bad)
    assert main(["view", str(bad), "--run", "0099"]) == 2
    (bad / "trajectories/0000.csv.gz").write_bytes(b"\x1f\x8b not gzip")
    assert main(["view", str(bad), "--run", "0000"]) == 2
    pd.DataFrame({"t_s": [0.0], "robot": [0]}).to_csv(bad / "trajectories/0000.csv.gz", index=False)
    assert main(["view", str(bad), "--run", "0000"]) == 2
    assert main(["view", str(lamp_folder), "--session", "s"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 5 and all(line.startswith("error: ") for line in lines), lines


def test_testbed_view_follows_a_session_someone_else_started(browser, tmp_path):
    """`testbed view --session S --connect ENDPOINT` against an emulator waiting for external agents: the page
    gets the scene, then states once the agents connect, and the run's end."""
    import urllib.request

    from tests.test_live import agent_process, start_external

    spec = spec_file(tmp_path, duration=3.0, robots=2)
    port, session, view_port = free_port(), "view" + os.urandom(4).hex(), free_port()
    thread, result = start_external(tmp_path, spec, session, port, mode="realtime", factor=3.0)
    viewer = subprocess.Popen([sys.executable, "-m", "runs.cli", "view", "--session", session, "--connect",
                               f"tcp/127.0.0.1:{port}", "--port", str(view_port)], cwd=ROOT, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    agents = []
    try:
        assert "view at" in viewer.stdout.readline()
        scene = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{view_port}/scene", timeout=10).read())
        assert scene["live"] and scene["scenario"] == "avoid"
        page = browser.new_page()
        page.goto(f"http://127.0.0.1:{view_port}/")
        page.wait_for_timeout(2000)  # the page asks before the run has a state: it must get one once there is
        agents = [agent_process(r, session, port) for r in range(2)]
        page.wait_for_function("window.viewState !== null && window.viewState.robots.length === 2", timeout=60000)
        page.wait_for_function("window.viewEnded !== undefined", timeout=60000)
        thread.join(timeout=60)
        assert result["live"].summary_status == "ok"
    finally:
        stop([viewer, *agents])


BLINKER = '''
from agents.api import Action


class BlinkAgent:
    """Turns in place with its LEDs on every other second: something for the recording to see."""

    def reset(self, info):
        self.speed = 0.3 * info.platform.max_wheel_speed_rad_s

    def step(self, obs):
        on = int(obs.t_s) % 2
        return Action(wheels=(self.speed, -self.speed), leds=(on,) * 8)
'''


def test_recorded_leds_and_fixes_are_replayed_and_watching_changes_nothing(browser, tmp_path, monkeypatch):
    """record.leds and record.fixes write what the scenario does not return; the rows and trajectories are
    the same with them on; the page shows the recorded LED states and fixes."""
    from agents import CONTROLLERS

    (tmp_path / "blink_example.py").write_text(BLINKER)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(CONTROLLERS, "blink", "blink_example:BlinkAgent")
    avoid = ROOT / "runs/experiments/avoid.toml"
    common = ["--runs", "1", "--quiet", "--jobs", "1", "--set", "params.controller=blink", "--set", "duration_s=6"]
    assert main(["run", str(avoid), "--out", str(tmp_path / "plain"), *common]) == 0
    assert main(["run", str(avoid), "--out", str(tmp_path / "leds"), *common, "--set", "record.leds=true"]) == 0
    for name in ("runs.csv", "robots.csv", "trajectories/0000.csv.gz"):
        assert (tmp_path / "plain" / name).read_bytes() == (tmp_path / "leds" / name).read_bytes(), name
    leds = pd.read_csv(tmp_path / "leds/leds/0000.csv.gz")
    assert set(leds.led) == {0, 1} and len(leds) == len(pd.read_csv(tmp_path / "leds/trajectories/0000.csv.gz"))
    lamp = tmp_path / "lamp"
    assert main(["run", str(ROOT / "runs/experiments/lamp_small.toml"), "--runs", "1", "--out", str(lamp), "--quiet",
                 "--set", "record.fixes=true", "--set", "params.radio_profile=generic"]) == 0
    fixes = pd.read_csv(lamp / "fixes/0000.csv.gz")
    assert fixes.frame.nunique() > 100 and set(fixes.robot) <= set(range(10))
    for folder, t_s, check in ((tmp_path / "leds", 3.5, "led"), (lamp, 20.0, "fixes")):
        server = ViewServer(Replay(folder, "0000"), live=False)
        try:
            page, errors = open_page(browser, server.url)
            state = seek(page, t_s)
            if check == "led":
                assert {r["led"] for r in state["robots"]} == {1}  # at 3.5 s every LED is on
                assert {r["led"] for r in seek(page, 2.5)["robots"]} == {0}
            else:
                assert state["fixes"] >= 8
                assert "tracker fix" in page.inner_text("#legend")
            assert not errors
        finally:
            server.close()
