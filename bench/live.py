"""Live-mode overhead: control ticks per wall second in lockstep with 1, 10 and 50 spawned agents,
next to the in-process run of the same scenario, and the same for camera-carrying agents (seed 001's
followers, 640 x 480 images on the wire), in one invocation.

Scenario: N e-pucks random-walking (avoid), 64 ms control period. Agent start-up (process spawn,
zenoh connect, info query) is timed apart from the run itself; per-tick overhead is
(live run wall time - in-process wall time) / ticks.

Usage: python bench/live.py [--robots 1 10 50] [--duration 30] [--image-duration 10]
"""

from __future__ import annotations

import argparse
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

# Scripts here are named like the packages they measure; keep this folder off the import path
# (spawned worker processes inherit the path).
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

from runs.live import LiveHub, run_live  # noqa: E402
from runs.runner import execute  # noqa: E402
from runs.scenarios import expand  # noqa: E402
from runs.spec import ExperimentSpec  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def timed(spec: ExperimentSpec) -> tuple[float, float, float, object]:
    """In-process wall time, live wall time (agent start-up excluded), start-up, live result."""
    run = expand(spec)[0]
    start = time.perf_counter()
    execute(run)
    inproc = time.perf_counter() - start
    startup = {}
    original = LiveHub.start

    def timed_start(self, _original=original, _startup=startup):
        t0 = time.perf_counter()
        _original(self)
        _startup["s"] = time.perf_counter() - t0
    LiveHub.start = timed_start
    try:
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            result = run_live(run, Path(tmp) / "live", f"tcp/127.0.0.1:{free_port()}", spec=spec)
            live = time.perf_counter() - start - startup["s"]
    finally:
        LiveHub.start = original
    assert result.summary_status == "ok", result
    return inproc, live, startup["s"], result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 10, 50])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--image-duration", type=float, default=10.0)
    args = parser.parse_args()
    print(f"{'robots':>6} {'ticks':>7} {'in-process ticks/s':>19} {'live ticks/s':>13} {'overhead us/tick':>17} "
          f"{'startup s':>10} {'slowdown':>9}")
    figures = {}
    for n in args.robots:
        spec = ExperimentSpec(scenario="avoid", seed=1, duration_s=args.duration, params={"robots": n},
                              record={"trajectories": False})
        inproc, live, startup, _ = timed(spec)
        ticks = int(n * args.duration / 0.064)
        print(f"{n:>6} {ticks:>7} {ticks / inproc:>19.0f} {ticks / live:>13.0f} "
              f"{(live - inproc) / ticks * 1e6:>17.0f} {startup:>10.2f} {live / inproc:>9.1f}")
        figures[n] = ticks / live
    # Images: seed 001's leader and five camera followers (the scenario's most), 640 x 480 BGR raw per tick
    followers, period = 5, 0.1
    spec = ExperimentSpec(scenario="leader_follower", seed=1, duration_s=args.image_duration,
                          params={"robots": followers + 1}, record={"trajectories": False})
    inproc, live, startup, _ = timed(spec)
    ticks = int((followers + 1) * args.image_duration / period)
    image_mb = followers * round(args.image_duration / period) * 640 * 480 * 3 / 1e6
    print(f"images: {followers} followers at 640 x 480, {ticks} ticks: in-process {ticks / inproc:.0f} ticks/s "
          f"(rendering included), live {ticks / live:.0f} ticks/s, {image_mb / live:.0f} MB/s of images")
    n = max(figures)
    print(f"robots={n} ticks_per_s_live={figures[n]:.0f} "
          + " ".join(f"ticks_per_s_live_{k}={v:.0f}" for k, v in sorted(figures.items()) if k != n)
          + f" image_agents={followers} image_ticks_per_s_live={ticks / live:.0f} "
          f"image_ticks_per_s_inprocess={ticks / inproc:.0f} image_mb_per_s={image_mb / live:.0f}")


if __name__ == "__main__":
    main()
