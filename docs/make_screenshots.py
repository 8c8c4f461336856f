"""Make docs/view_replay.png and docs/view_live.png: the browser view of a replayed and of a live lamp run.

1. Replay: one lamp_small run (e-puck profile) with its message log, at t = 50 s, just after a position
   packet went out (its radio lines drawn).
2. Live: `testbed live` of the same run in realtime at 4x, ten spawned agents, the tracker's fixes and the
   radio lines as they happen, 45 simulated seconds in.

Needs Debian's chromium (or TESTBED_CHROMIUM). Usage: python docs/make_screenshots.py
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

from playwright.sync_api import sync_playwright

from runs.cli import main as testbed
from runs.view.replay import Replay
from runs.view.server import ViewServer

ROOT = Path(__file__).resolve().parents[1]
LAMP = ROOT / "runs/experiments/lamp_small.toml"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    chromium = os.environ.get("TESTBED_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1200, "height": 720})
        folder = Path(tmp) / "lamp_small"
        assert testbed(["run", str(LAMP), "--runs", "1", "--out", str(folder), "--set", "record.messages=true",
                        "--quiet"]) == 0
        server = ViewServer(Replay(folder, "0000"), live=False)
        page.goto(server.url)
        page.wait_for_function("window.viewState !== null")
        replay = Replay(folder, "0000")
        sent = replay.messages[replay.messages.t_s > 50].t_s.iloc[0]
        page.fill("#seek", f"{sent + 0.02:.2f}")
        page.dispatch_event("#seek", "input")
        page.wait_for_function("window.viewState.radio > 0")
        page.mouse.move(*page.evaluate("[window.viewPx(window.viewState.robots[3].x_m), "
                                       "window.viewPy(window.viewState.robots[3].y_m)]"))
        page.wait_for_timeout(300)
        page.screenshot(path=ROOT / "docs/view_replay.png")
        server.close()

        port = free_port()
        live = subprocess.Popen([sys.executable, "-m", "runs.cli", "live", str(LAMP), "--out", str(Path(tmp) / "live"),
                                 "--mode", "realtime", "--factor", "4", "--listen", f"tcp/127.0.0.1:{free_port()}",
                                 "--view", str(port), "--set", "record.messages=true"],
                                stdout=subprocess.PIPE, text=True, cwd=ROOT)
        while not re.search(r"view at (http://\S+)", line := live.stdout.readline()):
            assert line, "testbed live ended without a view"
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_function("window.viewState !== null && window.viewState.t_s > 45", timeout=120000)
        page.wait_for_function("window.viewState.radio > 0", timeout=30000)
        page.screenshot(path=ROOT / "docs/view_live.png")
        live.terminate()
        live.wait()
        browser.close()
    print("wrote docs/view_replay.png and docs/view_live.png")


if __name__ == "__main__":
    main()
