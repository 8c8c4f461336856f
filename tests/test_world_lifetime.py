"""A world outliving everything else in its process."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_a_world_kept_until_the_interpreter_exits_does_not_crash_it():
    """pymunk frees a space through Python callbacks, dead by then: the space must be emptied before."""
    script = ("from testbed.arena import Arena\n"
              "from testbed.platforms import EPUCK\n"
              "from testbed.world import WORLD_LISTENERS, World\n"
              "kept = []\n"
              "WORLD_LISTENERS.set((kept.append,))  # a listener's world lives until finalization\n"
              "world = World(Arena(area_m=(1.0, 1.0)), 3)\n"
              "world.add_robot(EPUCK, (0.5, 0.5, 0.0))\n"
              "world.run(0.1)\n"
              "del world\n")
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-500:]
