"""Where the time goes: pyinstrument call trees of one lamp run and one scale run.

1. The lamp run of bench/lamp.py (seed 002, direct, triangle -> circle,
   analytic tracker, radio on), per-robot agents.
2. The scale scenario at ``--robots`` e-pucks (population agent, 1 Hz
   beacons) for ``--duration`` simulated seconds.

Each tree is pyinstrument's text output, with frames under 2 % of the run
hidden. Needs pyinstrument (``pip install -e '.[profile]'``; ``make
profile`` does it).

Usage: python bench/profile.py [--robots 1000] [--duration 2]
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

from pyinstrument import Profiler  # noqa: E402

from runs.scenarios.lamp import LAMP, LampParams  # noqa: E402
from runs.scenarios.scale import SCALE, ScaleParams  # noqa: E402
from runs.spec import RecordSpec, RunSpec, run_seed  # noqa: E402


def profiled(title: str, run) -> None:
    profiler = Profiler(interval=0.001)
    profiler.start()
    result = run()
    profiler.stop()
    print(f"=== {title}: {result.sim_time_s:.1f} s simulated")
    print(profiler.output_text(unicode=False, color=False, show_all=False, time="seconds",
                               processor_options={"filter_threshold": 0.02}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=2.0)
    args = parser.parse_args()
    lamp = RunSpec("0000", 0, "lamp", 0, run_seed(2002, 0), 640.0,
                   LampParams(first="triangle", second="circle"), RecordSpec(trajectories=False))
    profiled("lamp run", lambda: LAMP.run(lamp))
    scale = RunSpec("0000", 0, "scale", 0, 1, args.duration, ScaleParams(robots=args.robots),
                    RecordSpec(trajectories=False))
    profiled(f"scale, {args.robots} e-pucks, radio on", lambda: SCALE.run(scale))


if __name__ == "__main__":
    main()
