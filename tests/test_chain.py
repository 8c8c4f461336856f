"""Seed 000: chain rules, the Tail's recursive estimator, its radio updates, caging inference, experiments."""

import math

import numpy as np
import pandas as pd
import pytest

from agents.caging import fit_circle
from agents.chain_estimator import TailEstimator, features
from agents.chain_tail import pack_poses, unpack_poses
from runs.cli import main
from runs.scenarios.chain import Chain, ChainParams, head_schedule
from testbed.sensors import RangeBearingSensor

D = 0.08


class StraightOracle:
    """Stands in for trained networks on a straight chain at rest: the next robot is d further along."""

    def predict(self, inputs):
        x, y = inputs[0], inputs[1]
        r = math.hypot(x, y)
        return x + D * x / r, y + D * y / r, 0.0


def test_range_and_bearing_sees_ids_within_the_radius():
    poses = np.array([[0.0, 0.0, math.pi / 2], [0.0, 0.1, 0.0], [0.2, 0.0, 0.0]])
    seen = RangeBearingSensor(0.12, np.random.default_rng(0)).read(poses, 0)
    assert [(i, round(r, 6), round(b, 6)) for i, r, b in seen] == [(1, 0.1, 0.0)]  # straight ahead


def test_followers_settle_at_the_spacing_when_the_head_stops():
    p = ChainParams(robots=4, head_v_m_s=1e-9)
    chain = Chain(p, seed=2, head_schedule=head_schedule(p, 0.0))
    chain.world.robots[1].body.position = (0.16, 0.36)  # disturb a follower
    truth = chain.run(600)
    gaps = np.hypot(*np.diff(truth[-1, :, :2], axis=0).T)
    np.testing.assert_allclose(gaps, D, atol=0.004)


def test_estimator_recursion_places_every_robot_with_one_step_of_delay_per_level():
    n = 5
    est = TailEstimator(StraightOracle(), n, dict.fromkeys(range(1, n + 1), 0.0))
    for step in range(6):
        est.observe(step, (0.0, 0.0, 0.0), (D, 0.0))
    for k in range(3, n + 1):
        assert est.estimate(k, k - 3, (0.0, 0.0, 0.0)) == pytest.approx(((k - 1) * D, 0.0))
        assert est.estimate(k, 6 - (k - 2), (0.0, 0.0, 0.0)) is None  # not yet: level k-2 lags k-2 steps


def test_radio_poses_replace_estimates_at_their_step():
    est = TailEstimator(StraightOracle(), 4, dict.fromkeys(range(1, 5), 0.0))
    est.observe(0, (0.0, 0.0, 0.0), (D, 0.0))
    est.receive(0, (0.0, 0.0, 0.0), {2: (D, 0.0, 0.0), 3: (0.15, 0.01, 0.0), 4: (0.3, 0.0, 0.0)})
    for step in range(1, 4):
        est.observe(step, (0.0, 0.0, 0.0), (D, 0.0))
    assert est.estimate(3, 0, (0.0, 0.0, 0.0)) == pytest.approx((0.15, 0.01))  # received, never overwritten
    assert est.estimate(4, 0, (0.0, 0.0, 0.0)) == pytest.approx((0.3, 0.0))


def test_poses_frame_round_trip_and_malformed_frames():
    poses = [(0.1234, 0.5678, 3.0), (1.0, -0.2, -1.5)]
    step, back = unpack_poses(pack_poses(77, poses))
    assert step == 77 and np.allclose(back, poses, atol=1e-4)
    assert unpack_poses(b"\x01") is None and unpack_poses(pack_poses(1, poses)[:-1]) is None


def test_features_are_in_the_tail_frame():
    tail = (1.0, 1.0, math.pi / 2)
    f = features(tail, (1.0, 1.1, math.pi / 2), (1.0, 1.2))
    assert f == pytest.approx([0.1, 0.0, 0.0, 0.2, 0.0])


def test_fit_circle():
    a = np.linspace(0.3, 2.0, 30)
    centre, radius = fit_circle(np.column_stack([0.6 + 0.08 * np.cos(a), 0.35 + 0.08 * np.sin(a)]))
    assert centre == pytest.approx([0.6, 0.35]) and radius == pytest.approx(0.08)


def test_chain_dataset_from_the_cli(tmp_path):
    out = tmp_path / "cd"
    assert main(["run", "runs/experiments/chain_dataset.toml", "--out", str(out), "--quiet", "--runs", "2",
                 "--set", "duration_s=3.3", "--jobs", "1"]) == 0
    data = pd.read_csv(out / "datasets/0001.csv")
    assert sorted(data.replicate.unique()) == [0, 1, 2, 3, 4]
    assert len(data) == 5 * 99  # 100 steps, features need step t+1
    assert {"f_x2", "target_x3", "target_dtheta2", "x3", "theta1"} <= set(data.columns)
    assert data.f_x2.between(0.05, 0.12).all()  # robot 2 stays about d ahead of the Tail


def test_chain_estimate_and_caging_run_from_the_cli(tmp_path):
    out = tmp_path / "ce"
    common = ["--set", "params.epochs=2", "--set", "params.training_steps=40", "--quiet", "--jobs", "1"]
    assert main(["run", "runs/experiments/chain_estimate.toml", "--out", str(out), "--runs", "1",
                 "--set", "duration_s=3.3", *common]) == 0
    errors = pd.read_csv(out / "estimates/0000.csv")
    assert set(errors.chain_index) == {3, 4, 5} and (errors.error_m >= 0).all()
    robots = pd.read_csv(out / "robots.csv")
    assert list(robots.first_step) == [1, 2, 3]  # one more step of delay per robot further ahead
    assert main(["plot", str(out), "--out", str(tmp_path / "errors.png")]) == 0
    assert (tmp_path / "errors.png").stat().st_size > 10_000
    cage = tmp_path / "cg"
    assert main(["run", "runs/experiments/caging.toml", "--out", str(cage), "--runs", "1", "--set", "duration_s=5",
                 "--set", "params.chain.epochs=2", "--set", "params.chain.training_steps=40", "--quiet",
                 "--jobs", "1"]) == 0
    runs = pd.read_csv(cage / "runs.csv")
    assert "caged" in runs.columns and runs.head_found_object_s[0] > 0
