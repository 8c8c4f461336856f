"""Seed 000's caging demonstration (Sec. X-B4, Fig. 2): six robots, a virtual disc, Head and Tail.

The chain starts at the bottom left, pointing at a virtual circular object
in the middle of the arena. The Head drives until it senses the object and
then circles it counter-clockwise; Followers keep the chain rule and a
potential field off the object; the Tail runs the estimator
(``agents.chain_tail``, networks trained as in ``chain_estimate``) and, when
its estimate of the Head turns (``agents.caging``), circles the estimated
object clockwise; when Head and Tail sense each other both switch to the
Follower rule. With ``assist = false`` the Tail only follows: the paper's
observation that Head and Followers alone do not cage the object.

The desired circle holds the chain at its spacing: radius n d / (2 pi).
Caged means, at the end, every robot within ``radial_tolerance_m`` of that
circle and no angular gap between neighbours around it over
``max_gap_deg``. The object's size and the caging thresholds are not in
the paper (approximate).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from pydantic import Field

from agents.chain_estimator import absolute, relative
from runs.scenarios.base import RunResult
from runs.scenarios.chain import Chain, ChainParams, head_schedule, period_of, scale_of, trained_nets
from runs.scenarios.columns import METRIC, pick
from runs.spec import RunSpec, SpecError, Strict
from testbed.recording import TrajectoryRecorder


class CagingParams(Strict):
    robots: int = Field(6, ge=4, le=12)
    """Robots in the chain (seed 000's Fig. 2: six)."""
    assist: bool = True
    """Whether the Tail circles the object once it infers caging (false: it only follows)."""
    object_radius_m: float = Field(0.04, gt=0)
    """The virtual object's radius (GRITSBot scale; approximate)."""
    window_steps: int = Field(150, ge=5)
    """Steps of the Tail's estimates over which it looks for the Head's turn."""
    turn_threshold_rad: float = Field(0.35, gt=0)
    """A turn of the estimated Head path larger than this means the Head is circling."""
    k_radial: float = Field(2.0, gt=0)
    """Gain pulling a circling robot onto the cage circle."""
    k_object: float = Field(2.0, gt=0)
    """Gain of the Followers' potential field off the object."""
    radial_tolerance_m: float = Field(0.03, gt=0)
    """Caged needs every robot this close to the cage circle at the end (GRITSBot scale)."""
    max_gap_deg: float = Field(120.0, gt=0, le=360)
    """Caged needs no angular gap between neighbours around the object larger than this."""
    heading_noise_rad: float = Field(0.001, ge=0)
    """The estimator's training heading noise (``ChainParams.heading_noise_rad``)."""
    chain: ChainParams = ChainParams(mode="estimate", head_v_m_s=0.02)
    """The chain's own parameters (spacing, gains, platform, training); mode and robots are set by caging."""


class CagingScenario:
    name = "caging"
    Params = CagingParams
    metrics: ClassVar[dict[str, str]] = {
        **pick(METRIC, "sim_time_s"),
        "caged": "Every robot within radial_tolerance_m of the cage circle and no gap over max_gap_deg, at the end",
        "max_gap_deg": "The largest angular gap between neighbours around the object at the end",
        "mean_radial_error_m": "Mean distance of the robots from the cage circle at the end",
        "max_radial_error_m": "Largest such distance",
        **{f"{event}_s": f"When {what} (empty: never)" for event, what in (
            ("head_found_object", "the Head first sensed the object"),
            ("head_met_tail", "the Head sensed the Tail"),
            ("tail_found_object", "the Tail first sensed the object"),
            ("tail_inferred_caging", "the Tail inferred from its estimates that the Head circles"),
            ("tail_met_head", "the Tail sensed the Head"))},
        "object_centre_estimate_error_m": "Distance between the Tail's estimate of the object's centre, in the "
                                          "world, and the centre (empty: no inference)",
        **pick(METRIC, "robot_collisions"),
    }
    robot_columns: ClassVar[dict[str, str]] = {"chain_index": "Place in the chain: 1 is the Tail",
                     "role": "`tail`, `follower` or `head`",
                     "final_radius_m": "Distance from the object's centre at the end",
                     "radial_error_m": "Distance from the cage circle at the end"}

    def check(self, p: CagingParams) -> None:
        cage = p.robots * p.chain.d_m / (2 * math.pi)
        if cage <= p.object_radius_m + 0.015:
            raise SpecError("params.object_radius_m", f"the ring of {p.robots} robots at {p.chain.d_m} m spacing "
                            f"has radius {cage:.3f} m: the object must be smaller than {cage - 0.015:.3f} m")

    def run(self, run: RunSpec) -> RunResult:
        p: CagingParams = run.params
        q = p.chain.model_copy(update={"robots": p.robots, "mode": "estimate",
                                       "heading_noise_rad": p.heading_noise_rad})
        s = scale_of(q)
        nets = trained_nets(q.model_copy(update={"mode": "dataset", "robots": 3}).model_dump_json())
        centre = (0.6 * s, 0.35 * s)
        cage = p.robots * q.d_m * s / (2 * math.pi)
        start = (0.05 * s, 0.05 * s)
        heading = math.atan2(centre[1] - start[1], centre[0] - start[0])
        common = {"cage_radius_m": cage, "k_radial": p.k_radial, "k_object": p.k_object}
        tail = {"nets": {"x": nets.x.to_dict(), "y": nets.y.to_dict(), "theta": nets.theta.to_dict()},
                "initial_headings": dict.fromkeys(range(1, p.robots + 1), 0.0), "assist": p.assist,
                "window_steps": p.window_steps, "turn_threshold_rad": p.turn_threshold_rad}

        def controller(k: int) -> str:
            return "caging_tail" if k == 1 else "caging_head" if k == p.robots else "caging_follower"
        chain = Chain(q, run.seed, head_schedule(q), controller, lambda k: {**common, **(tail if k == 1 else {})},
                      start=(*start, heading), obj=(centre, p.object_radius_m * s))
        recorder = TrajectoryRecorder(chain.world, run.record.trajectory_rate_hz)
        steps = max(2, round(run.duration_s / period_of(q)))
        truth = chain.run(steps)
        final = truth[-1]
        rel = final[:, :2] - np.array(centre)
        radii = np.hypot(rel[:, 0], rel[:, 1])
        angles = np.sort(np.degrees(np.arctan2(rel[:, 1], rel[:, 0])))
        gaps = np.diff(np.concatenate([angles, [angles[0] + 360.0]]))
        radial_error = np.abs(radii - cage)
        caged = bool((radial_error < p.radial_tolerance_m * s).all() and gaps.max() < p.max_gap_deg)
        head, tail = chain.agents[p.robots].report(), chain.agents[1].report()
        events = dict(head["events"] + tail["events"])
        centre_error = float("nan")
        if tail["centre_estimate"] is not None:
            step = events["tail_inferred_caging"]
            in_tail_frame = relative(tuple(tail["odometry"][step]), tuple(tail["centre_estimate"]))
            wx, wy = absolute(tuple(truth[step, 0]), in_tail_frame)  # where the Tail believes it is, in the world
            centre_error = math.hypot(wx - centre[0], wy - centre[1])
        period = period_of(q)
        metrics = {"sim_time_s": steps * period, "caged": caged, "max_gap_deg": float(gaps.max()),
                   "mean_radial_error_m": float(radial_error.mean()), "max_radial_error_m": float(radial_error.max()),
                   **{f"{name}_s": round(step * period, 3) for name, step in sorted(events.items())},
                   "object_centre_estimate_error_m": centre_error,
                   "robot_collisions": chain.world.robot_contacts}
        robots = [{"chain_index": k + 1, "role": "tail" if k == 0 else "head" if k == p.robots - 1 else "follower",
                   "final_radius_m": float(radii[k]), "radial_error_m": float(radial_error[k])}
                  for k in range(p.robots)]
        return RunResult(status="ok", metrics=metrics, robots=robots,
                         trajectories=recorder.rows() if run.record.trajectories else None, sim_time_s=steps * period)


CAGING = CagingScenario()
