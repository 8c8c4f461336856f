"""Seed 003: two Khepera IV push a long box to a goal, helped by a corner Observer camera.

Wiring (loop functions, in ARGoS' words):
- The box (33 x 4.4 in, 7.2 in tall; thesis Sec. 5.1) is a pymunk body with
  Coulomb floor friction spread over its footprint, so pushed at one end it
  pivots near the other (``testbed.arena.MovableObject``). Its mass and
  friction are not in the thesis: a cardboard box of about 0.3 kg with
  mu 0.4 on the lab floor (approximate), light enough for one robot to push
  (the ALIGN behaviour relies on that), as in the thesis.
- The goal is the thesis' green box, 7.1 x 6.8 in, a static obstacle (its
  height, 0.15 m, is approximate). The trial ends when the box touches it
  or, where the experiment says so, when the box centre comes within
  ``stop_within_px`` of the goal in the Observer's image.
- The Observer (``tracker.observer``): the thesis' Logitech C920 at its
  native 1920 x 1080 (70.4 degrees horizontal, from the 78 degree diagonal
  of Logitech's datasheet) at ``observer_fps``, 9.5 ft above the floor and
  4 in from the ceiling, in the room's corner (Sec. 3: "in a corner or an
  edge"; ``observer_mount``), aimed so the arena is centred in its image
  (the old placement, outside the arena's corner along its diagonal, is
  ``observer_mount = "outside_corner"``); it renders the
  scene, finds the colour blobs with OpenCV and broadcasts their pixels,
  untranslated, from a radio node at the camera
  (``agents.box_wire.ObserverPacket``). The thesis does not give the
  resolution it used; its pixel thresholds are read against this one.
- Each robot's camera (``testbed.column_camera``, 192 x 144, lens 2.5 cm
  up; thesis Sec. 3.1 and 5.1; blurred and with colour noise, both
  approximate) sees the box with its red markers, the goal,
  the room walls and the other robot, and runs at the 10 Hz control tick
  (the thesis' loop rate is not given: approximate).
- Arena 1 is 12 x 11 ft and Arena 2 22 x 8 ft, with 2 m of free floor
  around them inside the room's walls (approximate).

Layouts (Sec. 5.3): A, the box aligned, the goal about 2.6 m ahead (the
thesis' 10 ft does not fit the 11 ft arena with the box's width); B, the
box at the bottom right at 0 degrees, the goal at the top left, about
3.4 m away (45 degrees off alignment); C, Arena 2, corner to corner, larger
markers; D, random box and goal places and box orientation; E, as A but the
robots start anywhere, so SEARCH has to find the box. Placement jitter and
D's and E's draws come from the run's seed.

Metrics (Sec. 5.2), sampled once a second: ``path_efficiency`` = (start
distance to the goal - end distance to the goal) / distance travelled by the
box centre (the thesis' "shortest distance" read as the part of it the box
had to cover: it stops at contact, never at the goal's centre);
``angular_displacement_deg`` between the markers' axis at start and end;
``cumulative_angular_displacement_deg``, the sum over samples;
``final_distance_m`` between box and goal centres (and ``_px``, in the
Observer's image); ``completion_time_s`` (empty on a timeout). The thesis
measures these in the Observer's pixels; here the metres come from the
simulator's truth and the pixel variants from the Observer's frames.
"""

from __future__ import annotations

import itertools
import math
from typing import ClassVar, Literal

import numpy as np
import pymunk
from pydantic import Field

from agents.box_pusher import STATES
from agents.box_wire import ObserverPacket
from radio.basestation import Basestation
from radio.config import RadioConfig
from runs.scenarios.base import RunResult, attach_radio, make_agent
from runs.scenarios.collect import robot_row
from runs.scenarios.columns import ROBOT, pick
from runs.spec import RunSpec, SpecError, Strict
from testbed.arena import MOVABLE, Arena, MovableObject
from testbed.column_camera import ColumnCamera, Face, box_faces, render
from testbed.platforms import KHEPERA_IV
from testbed.recording import TrajectoryRecorder
from testbed.world import World
from tracker.observer import (
    MARKER_BGR,
    NoiseBank,
    ObserverScene,
    corner_camera,
    find_blobs,
    mounted_camera,
    render_scene,
)

INCH = 0.0254
GOAL = 5  # pymunk collision type of the goal
ARENAS = {1: (12 * 12 * INCH, 11 * 12 * INCH), 2: (22 * 12 * INCH, 8 * 12 * INCH)}
ROOM_MARGIN_M = 2.0
"""Free floor between each arena and the room's walls (approximate: the thesis names the room, not its size)."""
BOX_BGR, GOAL_BGR, WALL_BGR, ROBOT_BGR = (60, 110, 150), (40, 200, 40), (170, 170, 170), (50, 50, 50)


class BoxParams(Strict):
    experiment: Literal["A", "B", "C", "D", "E"] = "A"
    """The thesis' layout (Sec. 5.3; see the module's docstring)."""
    box_length_m: float = Field(33 * INCH, gt=0)
    """The box's length (thesis: 33 in)."""
    box_width_m: float = Field(4.4 * INCH, gt=0)
    """Its width (thesis: 4.4 in)."""
    box_height_m: float = Field(7.2 * INCH, gt=0)
    """Its height (thesis: 7.2 in)."""
    box_mass_kg: float = Field(0.3, gt=0)
    """Its mass (not in the thesis: a cardboard box, approximate)."""
    box_floor_friction: float = Field(0.4, ge=0)
    """Coulomb friction between box and floor (approximate)."""
    box_friction_cells: int = Field(16, ge=1)
    """The floor friction is spread over the box's footprint on a grid of this many cells along its length
    (5 cm cells: 32 points), so the box pivots about a dragging end as a real one does; 1: all of it at the
    centre, where the box can only turn about its centre (the model before; ``testbed.arena``)."""
    marker_m: float | None = None
    """Marker square's side: 4.5 in, and 6 in cubes in experiment C (the thesis: "larger", no size)."""
    goal_m: tuple[float, float] = (7.1 * INCH, 6.8 * INCH)
    """The goal box's footprint (thesis: 7.1 x 6.8 in)."""
    goal_height_m: float = Field(0.15, gt=0)
    """The goal box's height (approximate)."""
    stop_within_px: float | None = None
    """Stop when the box centre is this close to the goal in the Observer's image (B: 160, C: 40; D, E: 160)."""
    observer_height_m: float = Field(9.5 * 12 * INCH, gt=0)
    """The Observer camera's height above the floor (thesis: 9.5 ft)."""
    observer_mount: Literal["room_corner", "room_edge", "outside_corner"] = "room_corner"
    """Where the Observer hangs (thesis Sec. 3: "in a corner or an edge" of the room; Sec. 5.1: 9.5 ft above
    the floor, 4 in from the ceiling). ``room_corner``: in the room's corner by the arena's lower-left corner;
    ``room_edge``: at the middle of the room's wall along the arena's lower side. Both hang
    ``observer_inset_m`` from the walls and are aimed so the arena sits centred in the image.
    ``outside_corner``: the model before, ``observer_back_m`` out along the arena's diagonal, aimed at its
    centre."""
    observer_inset_m: float = Field(4 * INCH, ge=0)
    """How far from the room's walls the camera hangs (the thesis gives 4 in from the ceiling; the same from
    the walls is approximate)."""
    observer_back_m: float | None = None
    """``outside_corner`` only: the camera's offset outside the arena's corner along its diagonal (default
    2.5 m for Arena 1, 3 m for Arena 2, the least that keeps the floor in view)."""
    observer_fps: float = Field(2.0, gt=0, le=30)
    """Frames the Observer segments and sends per second (the thesis does not say: approximate)."""
    observer_noise: float = Field(2.0, ge=0)
    """Gaussian pixel noise of the Observer's images (0-255 scale)."""
    control_period_s: float = Field(0.1, gt=0)
    """The pushers' control tick (and their cameras' frame period; approximate)."""
    eye_blur_sigma_px: float = Field(0.5, ge=0)
    """Blur of the Khepera's camera at 192 x 144, a Gaussian standing for a pixel's area (sigma 0.29 px for a
    square pixel) and a lens spot of about a pixel. Neither the thesis nor a datasheet at hand gives it:
    approximate. 0: sharp."""
    eye_noise_std: float = Field(2.0, ge=0)
    """Its colour noise, per pixel and channel (0-255 scale; approximate, the kernel's default camera noise).
    0: none."""
    delta_tau_px: float = Field(30.0, gt=0)
    """Below this misalignment (Observer pixels) the robots push together, else they align the box first."""
    push_limits_s: tuple[float, float] = (4.0, 6.0)
    """Tmin and Tmax of the cooperative push (the thesis studies 4-6 s against 5-8 s)."""
    push_s_per_px: float = Field(0.02, gt=0)
    """A cooperative push lasts this much per pixel of the box's distance to the goal, within push_limits_s."""
    align_push_s: float = Field(2.0, gt=0)
    """Length of one aligning push (approximate)."""
    wait_timeout_s: float = Field(10.0, gt=0)
    """A robot waiting for its partner backs off after this long."""


def rectangle(centre, length, width, angle) -> np.ndarray:
    """Corners, counter-clockwise from the rear right, of a ``length`` x ``width`` rectangle turned by ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    local = np.array([[-length / 2, -width / 2], [length / 2, -width / 2], [length / 2, width / 2],
                      [-length / 2, width / 2]])
    return local @ np.array([[c, s], [-s, c]]) + np.asarray(centre)


def marker_squares(corners: np.ndarray, marker_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The two marker patches on the box's top, one at each end, each ``marker_m`` long."""
    a, b, c, d = corners
    f = marker_m / float(np.hypot(*(b - a)))
    return (np.array([a, a + f * (b - a), d + f * (c - d), d]), np.array([b + f * (a - b), b, c, c + f * (d - c)]))


class BoxTransportScenario:
    name = "box_transport"
    Params = BoxParams
    metrics: ClassVar[dict[str, str]] = {
        "stop_reason": "`goal` (the box touched the goal), `goal_px` (within stop_within_px in the Observer's "
                       "image) or `duration` (the run's duration ran out: status timeout)",
        "completion_time_s": "When the box reached the goal (empty on a timeout)",
        "path_efficiency": "(start distance - end distance to the goal) / distance the box centre travelled",
        "angular_displacement_deg": "Angle between the box's axis at the start and at the end",
        "cumulative_angular_displacement_deg": "Sum of the box's turns between once-a-second samples",
        "final_distance_m": "Distance between box and goal centres at the end",
        "start_distance_m": "The same at the start",
        "box_travel_m": "Distance the box centre travelled (once-a-second samples)",
        "final_distance_px": "Box to goal distance in the Observer's last complete frame",
        "path_efficiency_px": "path_efficiency measured in the Observer's frames, as the thesis does",
        "observer_frames": "Frames the Observer segmented and sent",
        "observer_incomplete_frames": "Of those, frames in which the box or the goal was not found",
        "cooperative_pushes": "Cooperative pushes begun, both robots",
        "align_pushes": "Aligning pushes begun, both robots",
        "malformed_frames": "Radio frames the pushers could not decode and dropped, both robots"}
    robot_columns: ClassVar[dict[str, str]] = {
        **pick(ROBOT, "robot", "distance_m"),
        **{f"{state}_s": f"Time this robot spent in the `{state}` behaviour" for state in STATES},
        **{f"{state}_entries": f"Times it entered `{state}`" for state in STATES},
        **pick(ROBOT, "robot_collisions")}

    def arena_size(self, p: BoxParams) -> tuple[float, float]:
        return ARENAS[2 if p.experiment == "C" else 1]

    def arena(self, p: BoxParams, movables: tuple[MovableObject, ...] = ()) -> Arena:
        return Arena(area_m=self.arena_size(p), lines=False, table_margin_m=ROOM_MARGIN_M, movables=movables)

    def settings(self, p: BoxParams) -> tuple[float, float | None, float]:
        marker = p.marker_m or (6 * INCH if p.experiment == "C" else 4.5 * INCH)
        stop = p.stop_within_px if p.stop_within_px is not None else {"A": None, "C": 40.0}.get(p.experiment, 160.0)
        back = p.observer_back_m if p.observer_back_m is not None else (3.0 if p.experiment == "C" else 2.5)
        return marker, stop, back

    def camera(self, p: BoxParams):
        _, _, back = self.settings(p)
        length, width = self.arena_size(p)
        floor, lens = (0.0, 0.0, length, width), {"width_px": 1920, "height_px": 1080, "hfov_deg": 70.4,
                                                   "noise_std": p.observer_noise}
        if p.observer_mount == "outside_corner":
            return corner_camera(floor, p.observer_height_m, back, **lens)
        wall = -ROOM_MARGIN_M + p.observer_inset_m  # the room's lower and left walls, where the camera hangs
        x = wall if p.observer_mount == "room_corner" else length / 2
        return mounted_camera((x, wall, p.observer_height_m), floor, **lens)

    def check(self, p: BoxParams) -> None:
        if not 0 < p.push_limits_s[0] <= p.push_limits_s[1]:
            raise SpecError("params.push_limits_s", f"needs 0 < Tmin <= Tmax, got {list(p.push_limits_s)}")
        length, width = self.arena_size(p)
        if p.observer_back_m is not None and p.observer_mount != "outside_corner":
            raise SpecError("params.observer_back_m", "applies only with observer_mount = \"outside_corner\"")
        if p.observer_inset_m >= ROOM_MARGIN_M:
            raise SpecError("params.observer_inset_m", f"must be under the {ROOM_MARGIN_M} m of floor between the "
                            "room's walls and the arena")
        px = self.camera(p).project(np.array([[0, 0, 0], [length, 0, 0], [length, width, 0], [0, width, 0]]))
        if not ((px >= 0) & (px < (1920, 1080))).all():
            if p.observer_mount == "outside_corner":
                raise SpecError("params.observer_back_m", "the Observer does not see the whole arena from there; "
                                "move it further back")
            raise SpecError("params.observer_mount", f"from the {p.observer_mount.replace('_', ' ')} the Observer "
                            f"does not see the whole of Arena {2 if p.experiment == 'C' else 1}; try room_corner")

    @staticmethod
    def layout_rng(seed: int) -> np.random.Generator:
        """The layout's own stream (the world's streams are made later, from the same seed)."""
        return np.random.default_rng(np.random.SeedSequence([seed, 3]))

    def layout(self, p: BoxParams, rng: np.random.Generator):
        """Box centre and angle, goal centre, and the robots' poses."""
        length, width = self.arena_size(p)
        reach = p.box_width_m / 2 + KHEPERA_IV.radius_m + 0.15
        if p.experiment in ("A", "E"):
            box, angle, goal = (length / 2 + rng.uniform(-0.1, 0.1), 0.45), rng.uniform(-0.05, 0.05), (length / 2, 3.1)
        elif p.experiment == "B":
            box, angle, goal = (2.9, 0.6), rng.uniform(-0.17, 0.17), (0.45, 2.95)
        elif p.experiment == "C":
            box, angle, goal = (0.75, 0.55), rng.uniform(-0.17, 0.17), (length - 0.5, width - 0.5)
        else:
            while True:
                box = (rng.uniform(0.6, length - 0.6), rng.uniform(0.6, width - 0.6))
                goal = (rng.uniform(0.3, length - 0.3), rng.uniform(0.3, width - 0.3))
                if math.dist(box, goal) > 1.5:
                    break
            angle = rng.uniform(-math.pi / 2, math.pi / 2)
        normal = np.array([-math.sin(angle), math.cos(angle)])
        if normal @ np.subtract(goal, box) > 0:
            normal = -normal  # the robots start on the side away from the goal
        axis = np.array([math.cos(angle), math.sin(angle)])
        poses = []
        if p.experiment == "E":
            while len(poses) < 2:
                x, y = rng.uniform(0.2, length - 0.2), rng.uniform(0.2, width - 0.2)
                clear = (math.dist((x, y), box) > p.box_length_m / 2 + 0.2 and math.dist((x, y), goal) > 0.4
                         and all(math.dist((x, y), q[:2]) > 0.3 for q in poses))
                if clear:
                    poses.append((x, y, rng.uniform(-math.pi, math.pi)))
        else:
            for side in (-1, 1):
                x, y = np.asarray(box) + normal * reach + axis * side * (0.25 + rng.uniform(-0.05, 0.05))
                poses.append((float(x), float(y), math.atan2(-normal[1], -normal[0])))
        return box, float(angle), goal, poses

    def run(self, run: RunSpec) -> RunResult:
        p: BoxParams = run.params
        marker_m, stop_px, _ = self.settings(p)
        box0, angle0, goal, poses = self.layout(p, self.layout_rng(run.seed))
        outline = tuple(map(tuple, rectangle((0, 0), p.box_length_m, p.box_width_m, 0.0)))
        arena = self.arena(p, (MovableObject("box", outline, box0, angle0, p.box_mass_kg, p.box_floor_friction,
                                                   p.box_friction_cells),))
        world = World(arena, run.seed)
        box = world.movables["box"]
        goal_corners = rectangle(goal, *p.goal_m, 0.0)
        goal_shape = pymunk.Poly(world.space.static_body, [tuple(c) for c in goal_corners])
        goal_shape.collision_type = GOAL
        world.space.add(goal_shape)
        touched: list[float] = []

        def on_touch(arbiter, space, data) -> None:
            if not touched:
                touched.append(world.env.now)
                world.stop("goal")
        world.space.on_collision(MOVABLE, GOAL, begin=on_touch)
        for pose in poses:
            world.add_robot(KHEPERA_IV, pose)
        network = attach_radio(world, RadioConfig(), run.record.messages)
        camera = self.camera(p)
        station = Basestation(network, (camera.position_m[0], camera.position_m[1], camera.position_m[2]))

        def box_corners() -> np.ndarray:
            return rectangle(tuple(box.position), p.box_length_m, p.box_width_m, box.angle)

        statics = [Face(tuple(a), tuple(b), 0.5, WALL_BGR) for a, b in arena.wall_segments()]
        statics += [Face(tuple(goal_corners[k]), tuple(goal_corners[(k + 1) % 4]), p.goal_height_m, GOAL_BGR)
                    for k in range(4)]
        eye = ColumnCamera(noise_std=p.eye_noise_std, blur_sigma_px=p.eye_blur_sigma_px)
        agents = []
        for robot in world.robots:
            agent = make_agent("box_pusher")
            world.add_agent(robot, agent, {"observer_index": robot.id, "peer_id": 1 - robot.id,
                                           "t_min_s": p.push_limits_s[0], "t_max_s": p.push_limits_s[1],
                                           **{k: getattr(p, k) for k in ("delta_tau_px", "push_s_per_px",
                                                                          "align_push_s", "wait_timeout_s")}},
                            period_s=p.control_period_s)
            agents.append(agent)
            world.add_sensor(robot, "camera", self._eye(world, robot.id, eye, statics, box_corners, marker_m, p))
        frames: list[tuple[float, tuple | None, tuple | None]] = []
        noise = NoiseBank(camera, world.streams.get("observer/noise"))

        def observe(t_s: float) -> None:
            corners = box_corners()
            scene = ObserverScene((0.0, 0.0, *arena.area_m), tuple(map(tuple, corners)), p.box_height_m,
                                  tuple(tuple(map(tuple, m)) for m in marker_squares(corners, marker_m)),
                                  tuple(map(tuple, goal_corners)),
                                  p.goal_height_m, world.poses(), KHEPERA_IV.radius_m, 0.058)
            blobs = find_blobs(render_scene(camera, scene, noise), robots=len(world.robots))
            pixels = [tuple(round(v) for v in m) for m in blobs.markers] + [None] * (2 - len(blobs.markers))
            goal_px = tuple(round(v) for v in blobs.goal) if blobs.goal else None
            robots_px = tuple(tuple(round(v) for v in r) if r else None for r in blobs.robots)
            station.send(ObserverPacket(len(frames), pixels[0], pixels[1], goal_px, robots_px).encode())
            centre = None
            if None not in pixels[:2]:
                centre = ((pixels[0][0] + pixels[1][0]) / 2, (pixels[0][1] + pixels[1][1]) / 2)
            frames.append((t_s, centre, goal_px))
            if stop_px is not None and centre and goal_px and math.dist(centre, goal_px) <= stop_px:
                world.stop("goal_px")
        world.every(1.0 / p.observer_fps, observe, phase_s=0.05)
        samples: list[tuple[float, float, float, float]] = []
        world.every(1.0, lambda t: samples.append((t, box.position.x, box.position.y, box.angle)))
        recorder = TrajectoryRecorder(world, run.record.trajectory_rate_hz)
        reason = world.run(run.duration_s)
        samples.append((world.env.now, box.position.x, box.position.y, box.angle))
        return self._result(run, p, world, reason, samples, frames, goal, agents, network, recorder)

    @staticmethod
    def _eye(world: World, robot_id: int, eye: ColumnCamera, statics: list[Face], box_corners, marker_m, p):
        stream = world.streams.get(f"robot/{robot_id}/camera")

        def image(t_s: float) -> np.ndarray:
            poses = world.poses()
            faces = box_faces(box_corners(), p.box_height_m, BOX_BGR, marker_m, MARKER_BGR) + statics
            others = [(x, y, KHEPERA_IV.radius_m, 0.058, ROBOT_BGR) for k, (x, y, _) in enumerate(poses)
                      if k != robot_id]
            return render(eye, tuple(poses[robot_id]), faces, others, stream)
        return image

    def _result(self, run, p, world, reason, samples, frames, goal, agents, network, recorder) -> RunResult:
        s = np.array(samples)
        centres = s[:, 1:3]
        travelled = float(np.hypot(*np.diff(centres, axis=0).T).sum())
        start_d, end_d = math.dist(centres[0], goal), math.dist(centres[-1], goal)
        turns = np.abs(np.degrees(np.arccos(np.clip(np.cos(np.diff(s[:, 3])), -1, 1))))
        done = reason in ("goal", "goal_px")
        seen = [(t, c, g) for t, c, g in frames if c is not None and g is not None]
        px_path = sum(math.dist(a[1], b[1]) for a, b in itertools.pairwise(seen))
        reports = [agent.report() for agent in agents]
        metrics = {
            "stop_reason": reason, "completion_time_s": round(world.env.now, 3) if done else float("nan"),
            "path_efficiency": (start_d - end_d) / travelled if travelled > 1e-6 else float("nan"),
            "angular_displacement_deg": float(np.degrees(np.arccos(np.clip(math.cos(s[-1, 3] - s[0, 3]), -1, 1)))),
            "cumulative_angular_displacement_deg": float(turns.sum()),
            "final_distance_m": end_d, "start_distance_m": start_d, "box_travel_m": travelled,
            "final_distance_px": math.dist(seen[-1][1], seen[-1][2]) if seen else float("nan"),
            "path_efficiency_px": ((math.dist(seen[0][1], seen[0][2]) - math.dist(seen[-1][1], seen[-1][2])) / px_path
                                   if px_path > 0 else float("nan")),
            "observer_frames": len(frames), "observer_incomplete_frames": len(frames) - len(seen),
            "cooperative_pushes": sum(r["pushes"]["cooperative"] for r in reports),
            "align_pushes": sum(r["pushes"]["align"] for r in reports),
            "malformed_frames": sum(r["malformed"] for r in reports),
        }
        robots = []
        end = world.env.now
        for robot, report in zip(world.robots, reports, strict=True):
            spent = dict.fromkeys(STATES, 0.0)
            marks = [(0.0, "search")] + [(t, to) for t, _, to in report["transitions"]] + [(end, "")]
            for (t0, state), (t1, _) in itertools.pairwise(marks):
                spent[state] += t1 - t0
            entries = {f"{state}_entries": sum(1 for _, _, to in report["transitions"] if to == state)
                       for state in STATES}
            robots.append(robot_row(robot, self.robot_columns,
                                    {**{f"{state}_s": round(v, 3) for state, v in spent.items()}, **entries}))
        status = "ok" if done else "timeout"
        rows = None
        if run.record.trajectories:  # the robots, then the box as robot -1 (once a second)
            rows = recorder.rows() + [(round(t, 6), -1, float(x), float(y), float(a)) for t, x, y, a in samples]
        return RunResult(status=status, metrics=metrics, robots=robots, trajectories=rows, sim_time_s=end)


BOX_TRANSPORT = BoxTransportScenario()
