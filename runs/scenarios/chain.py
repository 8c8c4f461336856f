"""Seed 000: chains of Head, Followers and Tail; training data; the Tail's estimator; caging.

The arena is the Robotarium's 1.2 x 0.7 m with GRITSBot-sized robots
(0.03 m) and a 0.12 m range-and-bearing sensor radius (seed 000 Sec. X);
``platform = "epuck"`` or ``"thymio2"`` scales arena, spacing, sensor radius
and speed by the ratio of diameters. One step is one control tick of every
robot (all tick together, 33 ms for the GRITSBot, the Robotarium's step).

Modes:
- ``dataset``: a 3-robot chain whose Head drives at ``head_v_m_s`` and a
  constant turn rate ``head_omega_rad_s`` (seed 000 trains on five Head
  velocities by four k_t values, 800 steps each); every step's true poses,
  replicated ``noise_replicas`` times with Gaussian noise
  ``noise_sigma_m`` on each position and ``heading_noise_rad`` on each
  heading (seed 000: five replicas, 0.001 on each datum), and
  the Tail-frame features and targets of ``agents.chain_estimator``, in
  ``datasets/<run>.csv``.
- ``estimate``: trains the three networks on the 20 dataset treatments
  (same code, ``training_seed``), then runs an n-robot chain on a
  ``straight`` or ``curve`` Head path for the run's duration with the
  estimator on the Tail (``agents.chain_tail``), and optionally true poses
  over the radio every ``comm_every_steps``; errors per robot and step in
  ``estimates/<run>.csv``.
- ``caging``: see ``runs/scenarios/caging.py``.

Not in the paper, so approximate: d, k_f, the four k_t values, the Head's
speeds and turn rates, and the curve's schedule.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from agents.chain_estimator import ChainNets, features, relative
from agents.chain_tail import pack_poses
from agents.mlp import train
from radio.basestation import Basestation
from radio.config import RadioConfig
from runs.results import csv_bytes
from runs.scenarios.base import RunResult, attach_radio, in_process_agents, make_agent
from runs.scenarios.columns import METRIC, pick
from runs.spec import RunSpec, SpecError, Strict
from testbed.arena import Arena
from testbed.platforms import PLATFORMS
from testbed.rng import Streams
from testbed.sensors import RangeBearingSensor
from testbed.world import World

ROBOTARIUM_DIAMETER_M = 0.03
HEAD_OMEGAS_RAD_S = (-0.2, -0.1, 0.0, 0.1, 0.2)
"""Five Head velocity settings: straight and two curves each way (approximate)."""
K_T_VALUES = (10.0, 20.0, 30.0, 40.0)
"""Four Tail gains (approximate)."""


class ChainParams(Strict):
    mode: Literal["dataset", "estimate"] = "dataset"
    """``dataset``: training data from a 3-robot chain; ``estimate``: the Tail's estimator on an n-robot chain."""
    robots: int = Field(3, ge=3, le=12)
    """Robots in the chain, Tail and Head included."""
    platform: Literal["gritsbot", "epuck", "thymio2"] = "gritsbot"
    """The robot model; arena, spacing, sensor radius and speed scale with its diameter."""
    d_m: float = Field(0.08, gt=0)
    """The chain's spacing d in the motion rules (GRITSBot scale; approximate)."""
    k_f: float = Field(30.0, gt=0)
    """The Followers' gain k_f (approximate)."""
    k_t: float = Field(20.0, gt=0)
    """The Tail's gain k_t (approximate)."""
    head_v_m_s: float = Field(0.015, gt=0)
    """The Head's forward speed (GRITSBot scale)."""
    head_omega_rad_s: float = 0.0
    """The Head's constant turn rate in ``dataset`` mode."""
    path: Literal["straight", "curve"] = "straight"
    """The Head's path in ``estimate`` mode."""
    curve_omega_rad_s: float = 0.2
    """The curve: turn at this rate for steps 200-400, back for 400-600, then straight (approximate)."""
    sensor_radius_m: float = Field(0.12, gt=0)
    """Range of the range-and-bearing sensor (seed 000: 0.12 m)."""
    sensor_sigma_m: float = Field(0.0, ge=0)
    """Range-and-bearing noise (seed 000's reliability test: 0.001 on every input)."""
    noise_replicas: int = Field(5, ge=1)
    """Noisy copies of every step in the dataset (seed 000: five)."""
    noise_sigma_m: float = Field(0.001, ge=0)
    """Noise on each position of the replicas (seed 000: 0.001)."""
    heading_noise_rad: float = Field(0.001, ge=0)
    """Noise on the headings of the replicas. Seed 000 adds N(0, 0.001^2) to each datum; with that, the
    Tail's heading recursion drifts (about 1e-3 rad per step) and the estimates with it. Larger heading
    noise (0.05) teaches the networks to read a follower's heading from its displacement as well, which
    stops the drift: a deviation from the paper, kept as a parameter and compared in chain_estimate.toml."""
    training_seed: int = 0
    """Seed of the estimator's training (``estimate`` mode), apart from the run's seed."""
    training_steps: int = Field(800, ge=10)
    """Steps of each of the 20 training treatments (seed 000: 800)."""
    epochs: int = Field(500, ge=1)
    """Training epochs of each network."""
    comm_every_steps: int = Field(0, ge=0)
    """0: no communication; seed 000's variant: 150."""
    accuracy_m: float = Field(0.03, gt=0)
    """An estimate closer than this (the robot diameter) is accurate."""


def scale_of(p: ChainParams) -> float:
    return PLATFORMS[p.platform].spec.diameter_m / ROBOTARIUM_DIAMETER_M


def period_of(p: ChainParams) -> float:
    return PLATFORMS["gritsbot"].spec.control_period_s


class Chain:
    """A chain in a world: robots in a line along +x, Tail (chain index 1) at the back."""

    def __init__(self, p: ChainParams, seed: int, head_schedule: list[list[float]],
                 controller: Callable[[int], str] | None = None, extra_params: Callable[[int], dict] | None = None,
                 radio: bool = False, start: tuple[float, float, float] | None = None,
                 obj: tuple[tuple[float, float], float] | None = None) -> None:
        """``controller(k)`` (a registered name) and ``extra_params(k)`` by chain index (default: ``chain``,
        nothing);
        ``start`` is the Tail's pose (the others in a line ahead of it); ``obj`` a sensed virtual disc
        (centre, radius) that the range-and-bearing sensor reports as id -1."""
        s = scale_of(p)
        self.p, self.scale = p, s
        self.platform = PLATFORMS[p.platform]
        self.arena = Arena(area_m=(1.2 * s, 0.7 * s), lines=False, table_margin_m=0.0)
        self.world = World(self.arena, seed)
        self.period = period_of(p)
        self.obj = obj
        self.network = None
        if radio:
            self.network = attach_radio(self.world, RadioConfig(payload_limit_bytes=116))
        d = p.d_m * s
        x0, y0, h0 = start or (0.1 * s, 0.35 * s, 0.0)
        for k in range(1, p.robots + 1):
            self.world.add_robot(self.platform, (x0 + (k - 1) * d * math.cos(h0), y0 + (k - 1) * d * math.sin(h0), h0))
        self.ids = {k: k - 1 for k in range(1, p.robots + 1)}
        self.truth: list[np.ndarray] = []
        sensor_rng = self.world.streams.get("range_bearing")
        params = {"d_m": d, "k_f": p.k_f, "k_t": p.k_t, "projection_m": 0.05 * s, "robots": p.robots,
                  "ids": self.ids, "head_v_m_s": p.head_v_m_s * s,
                  "head_schedule": head_schedule}
        self.agents = {}
        for k in range(1, p.robots + 1):
            robot = self.world.robots[self.ids[k]]
            sensor = RangeBearingSensor(p.sensor_radius_m * s, sensor_rng, p.sensor_sigma_m * s,
                                        p.sensor_sigma_m / p.d_m)
            self.world.add_sensor(robot, "neighbours", self._reader(sensor, robot.id, record=k == 1))
            agent = make_agent(controller(k) if controller is not None else "chain")
            self.world.add_agent(robot, agent, {**params, "index": k, **(extra_params(k) if extra_params else {})},
                                 phase_s=0.0)
            self.agents[k] = agent

    def _reader(self, sensor: RangeBearingSensor, robot_id: int, record: bool):
        def read(t_s: float):
            poses = self.world.poses()
            if record:  # the Tail ticks first: its reading marks the step (evaluation only)
                self.truth.append(poses.copy())
            seen = sensor.read(poses, robot_id)
            if self.obj is not None:
                (cx, cy), radius = self.obj
                x, y, h = poses[robot_id]
                r = math.hypot(cx - x, cy - y)
                if r - radius <= sensor.radius_m:
                    seen += ((-1, r, math.remainder(math.atan2(cy - y, cx - x) - h, math.tau)),)
            return seen
        return read

    def run(self, steps: int) -> np.ndarray:
        """(steps, robots, 3) true poses at each step, by chain index - 1."""
        self.world.run((steps - 0.5) * self.period)
        order = [self.ids[k] for k in range(1, self.p.robots + 1)]
        return np.array(self.truth)[:, order]


def head_schedule(p: ChainParams, omega: float | None = None) -> list[list[float]]:
    period = period_of(p)
    if omega is not None:
        return [[0.0, omega]]
    if p.path == "straight":
        return [[0.0, 0.0]]
    w = p.curve_omega_rad_s
    return [[0.0, 0.0], [200 * period, w], [400 * period, -w], [600 * period, 0.0]]


def training_rows(truth: np.ndarray, rng: np.random.Generator, replicas: int, sigma_m: float,
                  heading_sigma_rad: float = 0.0) -> list[list[float]]:
    """Features and targets of every step of a 3-robot run, once per noisy replica."""
    rows = []
    for replica in range(replicas):
        noisy = truth.copy()
        noisy[:, :, :2] += rng.normal(0.0, sigma_m, noisy[:, :, :2].shape)
        noisy[:, :, 2] += rng.normal(0.0, heading_sigma_rad, noisy[:, :, 2].shape)
        for t in range(len(noisy) - 1):
            tail, follower, head = (tuple(noisy[t, k]) for k in range(3))
            f = features(tail, follower, tuple(noisy[t + 1, 1, :2]))
            # the follower's heading change over the step (ANN_theta's target; its heading at t+1 in the
            # tail's frame at t, the paper's target, is f[2] plus this)
            target = [*relative(tail, head[:2]), math.remainder(noisy[t + 1, 1, 2] - follower[2], math.tau)]
            rows.append([replica, t, *noisy[t].reshape(-1).tolist(), *f, *target])
    return rows


DATASET_COLUMNS = ("replicate", "step", *(f"{c}{k}" for k in (1, 2, 3) for c in ("x", "y", "theta")),
                   "f_x2", "f_y2", "f_theta2", "f_x2_next", "f_y2_next", "target_x3", "target_y3",
                   "target_dtheta2")


@functools.lru_cache(maxsize=4)
def trained_nets(p_json: str) -> ChainNets:
    """The three networks trained on the 20 treatments (cached per process: every estimate run shares them)."""
    p = ChainParams.model_validate_json(p_json)
    streams = Streams(p.training_seed)
    rows = []
    for i, omega in enumerate(HEAD_OMEGAS_RAD_S):
        for j, k_t in enumerate(K_T_VALUES):
            q = p.model_copy(update={"robots": 3, "k_t": k_t})
            with in_process_agents():  # training data, not the run's robots: no agents of its own in live mode
                chain = Chain(q, p.training_seed * 1000 + i * 10 + j, head_schedule(q, omega))
                truth = chain.run(p.training_steps)
            rows += training_rows(truth, streams.get(f"training/{i}/{j}"), p.noise_replicas,
                                  p.noise_sigma_m * scale_of(p), p.heading_noise_rad)
    data = np.array(rows)[:, 2 + 9:]
    x = data[:, :5]
    rng = streams.get("training/init")
    net_x = train(x, data[:, 5], rng, epochs=p.epochs)
    net_y = train(np.column_stack([x, data[:, 5]]), data[:, 6], rng, epochs=p.epochs)
    net_theta = train(np.column_stack([x, data[:, 5:7]]), data[:, 7], rng, epochs=p.epochs)
    return ChainNets(net_x, net_y, net_theta)


class ChainScenario:
    name = "chain"
    Params = ChainParams
    metrics: ClassVar[dict[str, str]] = {
        **pick(METRIC, "sim_time_s"),
        "steps": "Control steps run (every robot ticks once per step)",
        "samples": "Dataset rows written (``dataset``: steps times noise_replicas)",
        "mean_gap_tail_m": "Mean distance between the Tail and the Follower (``dataset``)",
        "mean_gap_head_m": "Mean distance between the Follower and the Head (``dataset``)",
        "head_travel_m": "How far the Head got from its start (``dataset``)",
        "head_mean_error_m": "Mean error of the Tail's estimate of the Head's position (``estimate``)",
        "head_max_error_m": "Largest such error (``estimate``)",
        "head_accurate_fraction": "Share of the Head's estimates closer than accuracy_m (``estimate``)",
        "all_accurate_fraction": "The lowest such share over the estimated robots (``estimate``)",
        "comm_frames_received": "True-pose broadcasts received (``estimate`` with comm_every_steps)",
    }
    robot_columns: ClassVar[dict[str, str]] = {
        "chain_index": "Place in the chain: 1 is the Tail, ``robots`` the Head (``estimate``; one row per "
                       "estimated robot, from 3)",
        "role": "`follower2`, ... or `head`",
        "estimates": "Steps on which the Tail had an estimate of this robot",
        "first_step": "The first such step (-1: none)",
        "mean_error_m": "Mean distance between estimate and truth, in the Tail's frame",
        "max_error_m": "Largest such distance",
        "accurate_fraction": "Share of estimates closer than accuracy_m",
    }
    files: ClassVar[dict[str, str]] = {
        "datasets/RUN.csv": "``dataset``: every step's true poses (x1..theta3, per noise replicate), the Tail-frame "
                            "features (f_*) and targets (target_*) of agents.chain_estimator",
        "estimates/RUN.csv": "``estimate``: per step and estimated robot, the estimate and the truth in the Tail's "
                             "frame and their distance (error_m)"}

    def check(self, p: ChainParams) -> None:
        if p.d_m >= p.sensor_radius_m:
            raise SpecError("params.d_m", f"the spacing must be under the sensor radius ({p.sensor_radius_m})")
        if p.mode == "dataset" and p.robots != 3:
            raise SpecError("params.robots", "the dataset mode trains on 3-robot chains")

    def run(self, run: RunSpec) -> RunResult:
        p: ChainParams = run.params
        steps = max(2, round(run.duration_s / period_of(p)))
        if p.mode == "dataset":
            return self._dataset(run, p, steps)
        return self._estimate(run, p, steps)

    def _dataset(self, run: RunSpec, p: ChainParams, steps: int) -> RunResult:
        chain = Chain(p, run.seed, head_schedule(p, p.head_omega_rad_s))
        truth = chain.run(steps)
        rows = training_rows(truth, chain.world.streams.get("dataset/noise"), p.noise_replicas,
                             p.noise_sigma_m * chain.scale, p.heading_noise_rad)
        gaps = np.hypot(*(truth[:, 1, :2] - truth[:, 0, :2]).T), np.hypot(*(truth[:, 2, :2] - truth[:, 1, :2]).T)
        metrics = {"sim_time_s": steps * chain.period, "steps": len(truth), "samples": len(rows),
                   "mean_gap_tail_m": float(gaps[0].mean()), "mean_gap_head_m": float(gaps[1].mean()),
                   "head_travel_m": float(np.hypot(*(truth[-1, 2, :2] - truth[0, 2, :2])))}
        return RunResult(status="ok", metrics=metrics, robots=[],
                         files={f"datasets/{run.run_id}.csv": csv_bytes(DATASET_COLUMNS, rows)},
                         sim_time_s=steps * chain.period)

    def _estimate(self, run: RunSpec, p: ChainParams, steps: int) -> RunResult:
        nets = trained_nets(p.model_copy(update={"mode": "dataset"}).model_dump_json())
        tail_params = {"nets": {"x": nets.x.to_dict(), "y": nets.y.to_dict(), "theta": nets.theta.to_dict()},
                       "initial_headings": dict.fromkeys(range(1, p.robots + 1), 0.0)}
        chain = Chain(p, run.seed, head_schedule(p), lambda k: "chain_tail" if k == 1 else "chain",
                      lambda k: tail_params if k == 1 else {}, radio=p.comm_every_steps > 0)
        if p.comm_every_steps:
            station = Basestation(chain.network, (0.6 * chain.scale, 0.35 * chain.scale, 0.3))
            every = p.comm_every_steps * chain.period

            def broadcast(t_s: float) -> None:
                step = round(t_s / chain.period)
                station.send(pack_poses(step, [tuple(r.pose) for r in chain.world.robots]))
            chain.world.every(every, broadcast, phase_s=every + 0.001)
        truth = chain.run(steps)
        estimates = chain.agents[1].report()["estimates"]  # the Tail's, in its frame
        rows, per_robot = [], []
        accuracy = p.accuracy_m * chain.scale
        for k in range(3, p.robots + 1):
            errors = []
            for t in range(len(truth)):
                est = estimates[str(k)][t] if t < len(estimates[str(k)]) else None
                if est is None:
                    continue
                true_rel = relative(tuple(truth[t, 0]), tuple(truth[t, k - 1, :2]))
                e = math.hypot(est[0] - true_rel[0], est[1] - true_rel[1])
                errors.append(e)
                rows.append((t, k, round(est[0], 6), round(est[1], 6), round(true_rel[0], 6), round(true_rel[1], 6),
                             round(e, 6)))
            e = np.array(errors)
            role = "head" if k == p.robots else f"follower{k - 1}"
            per_robot.append({"chain_index": k, "role": role, "estimates": len(e),
                              "first_step": int(steps - len(e)) if len(e) else -1,
                              "mean_error_m": float(e.mean()) if len(e) else float("nan"),
                              "max_error_m": float(e.max()) if len(e) else float("nan"),
                              "accurate_fraction": float((e < accuracy).mean()) if len(e) else 0.0})
        head = per_robot[-1]
        metrics = {"sim_time_s": steps * chain.period, "steps": len(truth),
                   "head_mean_error_m": head["mean_error_m"], "head_max_error_m": head["max_error_m"],
                   "head_accurate_fraction": head["accurate_fraction"],
                   "all_accurate_fraction": float(min(r["accurate_fraction"] for r in per_robot)),
                   "comm_frames_received": sum(c.received for c in chain.network.counters.values())
                   if chain.network else 0}
        columns = ("step", "chain_index", "x_est_m", "y_est_m", "x_true_m", "y_true_m", "error_m")
        return RunResult(status="ok", metrics=metrics, robots=per_robot,
                         files={f"estimates/{run.run_id}.csv": csv_bytes(columns, rows)},
                         sim_time_s=steps * chain.period)


CHAIN = ChainScenario()
