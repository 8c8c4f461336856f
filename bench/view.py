"""The browser view's frame rate in headless Chromium: a replay of 10 and of 1,000 robots, played at 1x.

For each N, a scale run of N e-pucks (population path, radio on, messages
recorded, trajectories at 10 Hz) is written to a temporary results folder,
then ``testbed view``'s server replays it to Debian's chromium driven by
Playwright; the page plays for ``--seconds`` of wall time and reports the
frames it drew per second (``window.viewFps``: each frame is one state asked
for, received over the WebSocket and drawn in one canvas pass). Headless
Chromium renders on the CPU here (no GPU), so a desktop browser draws at
least as fast.

With ``--no-messages`` the runs record no message log: robots only. The
radio lines are what costs (at most 500 a state, each stroked on its own).

Usage: python bench/view.py [--robots 10 1000] [--seconds 5] [--no-messages]
Final line: fps_<N>=... for each N.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

from runs.cli import main as testbed  # noqa: E402
from runs.view.replay import Replay  # noqa: E402
from runs.view.server import ViewServer  # noqa: E402

EXPERIMENT = """
scenario = "scale"
seed = 3
duration_s = {duration}
[params]
robots = {robots}
[record]
trajectories = true
trajectory_rate_hz = 10.0
messages = {messages}
"""


def fps(browser, folder: Path, seconds: float) -> tuple[float, int]:
    server = ViewServer(Replay(folder, "0000"), live=False)
    try:
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(server.url)
        page.wait_for_function("window.viewState !== null", timeout=30000)
        page.click("#play")
        time.sleep(seconds)
        rate = page.evaluate("window.viewFps")
        lines = page.evaluate("window.viewState.radio")
        draw_ms = page.evaluate("window.viewDrawMs")
        page.close()
        return rate, lines, draw_ms
    finally:
        server.close()


def main() -> None:
    from playwright.sync_api import sync_playwright

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[10, 1000])
    parser.add_argument("--seconds", type=float, default=5.0, help="wall seconds of playing per N")
    parser.add_argument("--no-messages", action="store_true", help="record no message log: robots only")
    args = parser.parse_args()
    chromium = os.environ.get("TESTBED_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    results = {}
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        for n in args.robots:
            spec = Path(tmp) / f"scale{n}.toml"
            spec.write_text(EXPERIMENT.format(duration=args.seconds + 2, robots=n,
                                              messages=str(not args.no_messages).lower()))
            folder = Path(tmp) / f"scale{n}"
            assert testbed(["run", str(spec), "--out", str(folder), "--quiet"]) == 0
            rate, lines, draw_ms = fps(browser, folder, args.seconds)
            results[n] = rate
            print(f"{n:>5} robots: {rate:.1f} frames/s in headless Chromium ({lines} radio lines in the last frame; "
                  f"drawing takes {draw_ms:.1f} ms of each frame, the rest is the state's trip)", flush=True)
        browser.close()
    print(" ".join(f"fps_{n}={rate:.1f}" for n, rate in results.items()))


if __name__ == "__main__":
    main()
