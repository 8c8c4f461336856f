"""A recorded run's state at any simulated time, from its results folder.

Poses come from the run's trajectory samples (``record.trajectories``),
linearly interpolated between two samples (heading the short way round), so
at a sample's time they are the recorded poses. Radio frames come from its
message log (``record.messages``), if recorded: each frame's fate at each
receiver is drawn for ``RADIO_LINE_S`` after it. LED states (``record.leds``)
and tracker fixes (``record.fixes``) are shown as last recorded at or before
the time asked. Not recorded, so not replayed: movable objects' motion (drawn
where they start).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from runs.render import find_run
from runs.spec import SpecError
from runs.view.scene import scene_of

RADIO_LINE_S = 0.3
"""How long a frame's line stays on the page, in simulated seconds."""
RADIO_LINES_MAX = 500
"""At most this many lines in one state (the newest): a storm of frames stays drawable (bench/view.py: with
2,000 lines a 1,000-robot replay fell to 6-26 frames/s in headless Chromium, from 60 without)."""


class Replay:
    def __init__(self, results: Path, run_id: str) -> None:
        if not results.is_dir():
            raise SpecError("DIR", f"{results} is not a folder")
        self.run, arena, traj = find_run(results, run_id)
        try:
            traj = traj.sort_values(["t_s", "robot"], kind="stable")
            self.times = np.unique(traj["t_s"].to_numpy(float))
            self.robots = np.unique(traj["robot"].to_numpy(int))
            shape = (len(self.times), len(self.robots))
            if len(traj) != shape[0] * shape[1] or not len(traj):
                raise ValueError("not one row per robot and sample")
            self.poses = traj[["x_m", "y_m", "heading_rad"]].to_numpy(float).reshape(*shape, 3)
        except (KeyError, ValueError) as e:
            raise SpecError("--run", f"trajectories/{run_id}.csv.gz is malformed: {e}") from None
        self.scene = scene_of(self.run, f"{results.name}, run {run_id} (seed {self.run.seed})", arena)
        self.scene["duration_s"] = float(self.times[-1])
        self.messages = self._messages(results / "messages" / f"{run_id}.csv.gz")
        self.scene["has_radio"] = self.messages is not None
        self.leds = self._table(results / "leds" / f"{run_id}.csv.gz", ["t_s", "robot", "led"])
        self.fixes = self._table(results / "fixes" / f"{run_id}.csv.gz", ["t_s", "robot", "x_m", "y_m"])
        self.scene["has_fixes"] = self.fixes is not None
        if self.messages is not None:  # as arrays: a state takes a slice of them, at the page's frame rate
            m = self.messages
            self._radio = (m["t_s"].to_numpy(float), m["source"].to_numpy(int), m["receiver"].to_numpy(int),
                           m["fate"].to_numpy(object))

    @staticmethod
    def _table(path: Path, columns: list[str]) -> pd.DataFrame | None:
        """A recording sorted by time (None: not recorded)."""
        if not path.exists():
            return None
        try:
            return pd.read_csv(path, usecols=columns).sort_values("t_s", kind="stable").reset_index(drop=True)
        except (ValueError, KeyError) as e:
            raise SpecError("--run", f"{path.parent.name}/{path.name} is malformed: {e}") from None

    @classmethod
    def _messages(cls, path: Path) -> pd.DataFrame | None:
        """The data frames of the message log that reached a receiver, by time (None: not recorded)."""
        m = cls._table(path, ["t_s", "kind", "source", "receiver", "fate"])
        if m is None:
            return None
        m = m[(m["kind"] == "data") & m["receiver"].notna() & (m["receiver"].astype(str) != "")]
        return m.assign(receiver=m["receiver"].astype(float).astype(int)).reset_index(drop=True)

    def state_at(self, t_s: float) -> dict[str, Any]:
        t = min(max(float(t_s), float(self.times[0])), float(self.times[-1]))
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        a = self.poses[k]
        if k + 1 < len(self.times) and t > self.times[k]:
            w = (t - self.times[k]) / (self.times[k + 1] - self.times[k])
            b = self.poses[k + 1]
            turn = np.remainder(b[:, 2] - a[:, 2] + math.pi, math.tau) - math.pi
            poses = np.column_stack([a[:, :2] + w * (b[:, :2] - a[:, :2]), a[:, 2] + w * turn])
        else:
            poses = a
        leds = self._leds_at(t)
        robots = [[int(r), float(x), float(y), float(h), leds.get(int(r)), 1]
                  for r, (x, y, h) in zip(self.robots, poses, strict=True)]
        state: dict[str, Any] = {"t_s": t, "rtf": None, "robots": robots, "movables": []}
        if self.fixes is not None:  # the last tracker frame at or before t
            times = self.fixes["t_s"].to_numpy()
            k = int(np.searchsorted(times, t, "right"))
            frame = self.fixes[self.fixes["t_s"] == times[k - 1]] if k else self.fixes.iloc[:0]
            state["fixes"] = [[int(r), float(x), float(y)] for r, x, y in zip(frame["robot"], frame["x_m"],
                                                                               frame["y_m"], strict=True)]
        if self.messages is not None:
            times, sources, receivers, fates = self._radio
            lo, hi = np.searchsorted(times, t - RADIO_LINE_S, "right"), np.searchsorted(times, t, "right")
            recent = slice(max(lo, hi - RADIO_LINES_MAX), hi)
            ages = np.round(t - times[recent], 4)
            state["radio"] = [list(line) for line in zip(sources[recent].tolist(), receivers[recent].tolist(),
                                                          fates[recent].tolist(), ages.tolist(), strict=True)]
        return state

    def _leds_at(self, t_s: float) -> dict[int, int]:
        """Each robot's LED state as last recorded at or before ``t_s`` (empty: not recorded)."""
        if self.leds is None:
            return {}
        times = self.leds["t_s"].to_numpy()
        k = int(np.searchsorted(times, t_s, "right"))
        if not k:
            return {}
        sample = self.leds[self.leds["t_s"] == times[k - 1]]
        return dict(zip(sample["robot"].astype(int).tolist(), sample["led"].astype(int).tolist(), strict=True))

    def robot_details(self, robot: int, t_s: float) -> dict[str, Any]:
        """Hover details: the pose now and, with a message log, the robot's reception so far."""
        details: dict[str, Any] = {"robot": robot}
        for r, x, y, h, *_ in self.state_at(t_s)["robots"]:
            if r == robot:
                details.update(x_m=round(x, 4), y_m=round(y, 4), heading_rad=round(h, 3))
        if self.messages is not None:
            m = self.messages
            mine = m[(m["receiver"] == robot) & (m["t_s"] <= t_s)]
            if len(mine):
                details["frames_heard_so_far"] = len(mine)  # above the cutoff at its radio
                details["received_of_those"] = round(float((mine["fate"] == "received").mean()), 3)
        return details
