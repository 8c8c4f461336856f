"""Recording what a scenario does not return, opt-in: LED states and tracker fixes, by watching the run.

``record.leds`` and ``record.fixes`` ask for them; ``testbed view`` replays
them. No scenario has to know: the watch registers with the kernel's hooks
(``testbed.world.WORLD_LISTENERS``, ``testbed.tracking.FRAME_LISTENERS``)
for the length of one run, samples the newest world's LEDs at the
trajectory rate (a process that only reads) and keeps every tracker frame,
and hands the rows back as the run's files. Watching never changes a run
(tested: the same trajectories with it on and off).
"""

from __future__ import annotations

from typing import Any

from runs.results import csv_gz_bytes
from runs.spec import RunSpec
from testbed.tracking import FRAME_LISTENERS
from testbed.world import WORLD_LISTENERS

LED_COLUMNS = ("t_s", "robot", "led")
FIX_COLUMNS = ("t_s", "frame", "robot", "x_m", "y_m")


class Watch:
    def __init__(self, run: RunSpec) -> None:
        self.run, self.record = run, run.record
        self.leds: list[tuple] = []
        self.fixes: list[tuple] = []
        self._tokens: tuple[Any, Any] | None = None
        self._world: Any = None

    def __enter__(self) -> Watch:
        watching = self.record.leds or self.record.fixes
        worlds = (*WORLD_LISTENERS.get(), self._watch) if watching else WORLD_LISTENERS.get()
        frames = (*FRAME_LISTENERS.get(), self._frame) if self.record.fixes else FRAME_LISTENERS.get()
        self._tokens = (WORLD_LISTENERS.set(worlds), FRAME_LISTENERS.set(frames))
        return self

    def __exit__(self, *exc: Any) -> None:
        worlds, frames = self._tokens
        WORLD_LISTENERS.reset(worlds)
        FRAME_LISTENERS.reset(frames)

    def _watch(self, world: Any) -> None:
        """The newest world is the run's (a scenario's earlier ones, seed 000's training chains, are not):
        what was recorded of an earlier world, LEDs and tracker fixes alike, is dropped."""
        self._world, self.leds, self.fixes = world, [], []
        if self.record.leds:
            world.every(1.0 / self.record.trajectory_rate_hz, lambda t_s, w=world: self._sample(w, t_s))

    def _sample(self, world: Any, t_s: float) -> None:
        if world is self._world:
            self.leds.extend((round(t_s, 6), r.id, int(r.led_on)) for r in world.robots)

    def _frame(self, frame: Any) -> None:
        self.fixes.extend((round(frame.t_s, 6), frame.frame_number, int(t.track_id), float(t.x_m), float(t.y_m))
                          for t in frame.tracks)

    def files(self) -> dict[str, bytes]:
        """The recordings asked for, as the run's files (``RunResult.files``)."""
        out = {}
        if self.record.leds:
            out[f"leds/{self.run.run_id}.csv.gz"] = csv_gz_bytes(LED_COLUMNS, self.leds)
        if self.record.fixes:
            out[f"fixes/{self.run.run_id}.csv.gz"] = csv_gz_bytes(FIX_COLUMNS, self.fixes)
        return out
