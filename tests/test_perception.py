"""Seed 001's perception pieces: labels on hand-checked geometry, the onboard camera and its detector,
and both experiments from the CLI."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from agents.camera_detector import CameraModel, detect
from runs.cli import main
from runs.scenarios.perception_labels import LabelConfig, label, nearest_records, visible
from testbed.geometry import to_robot_frame
from testbed.onboard_camera import OnboardCamera, render

NO_OFFSET = LabelConfig(camera_offset_m=0.0)
WALLS = (((0, 0), (4, 0)), ((4, 0), (4, 3)), ((4, 3), (0, 3)), ((0, 3), (0, 0)))


def test_robot_frame_is_x_forward_y_left():
    pose = np.array([1.0, 1.0, math.pi / 2])  # facing +y
    rel = to_robot_frame(pose, np.array([[1.0, 2.0], [0.0, 1.0]]))
    np.testing.assert_allclose(rel, [[1.0, 0.0], [0.0, 1.0]], atol=1e-12)


def test_field_of_view_edge():
    half = math.radians(35.0)
    inside = [2 * math.cos(half - 1e-3), 2 * math.sin(half - 1e-3)]
    outside = [2 * math.cos(half + 1e-3), -2 * math.sin(half + 1e-3)]
    behind = [-1.0, 0.0]
    assert list(visible(np.array([inside, outside, behind]), NO_OFFSET)) == [True, False, False]


def test_occlusion_hides_the_farther_of_two_within_five_degrees():
    near = [1.0, 0.0]
    far_hidden = [3 * math.cos(math.radians(4.9)), 3 * math.sin(math.radians(4.9))]
    far_clear = [3 * math.cos(math.radians(-5.1)), 3 * math.sin(math.radians(-5.1))]
    assert list(visible(np.array([far_hidden, near, far_clear]), NO_OFFSET)) == [False, True, True]


def test_labels_are_sorted_by_distance_and_capped_at_four():
    pose = np.array([0.0, 0.0, 0.0])
    neighbours = np.array([[3.0, 0.0], [1.0, 0.3], [2.0, -0.8], [1.5, 0.95], [2.5, 1.6], [4.0, -1.0]])
    ids = np.array([10, 11, 12, 13, 14, 15])
    labels = label(pose, neighbours, ids, NO_OFFSET)
    # distances 3.00, 1.04, 2.15, 1.78, 2.97, 4.12; bearings 0, 16.7, -21.8, 32.3, 32.6, -14.0 degrees:
    # 14 hides behind 13 (0.3 degrees apart, farther); of the other five the nearest four, nearest first
    assert [i for i, *_ in labels] == [11, 13, 12, 10]
    assert [d for *_, d in labels] == sorted(d for *_, d in labels)


def test_camera_offset_moves_the_bearing_origin():
    # 0.3 m ahead, 0.25 m left of the centre: 39.8 deg from the centre, 68 deg from a lens 0.2 m ahead
    rel = np.array([[0.3, 0.25]])
    assert visible(rel, NO_OFFSET)[0] == False  # noqa: E712
    assert visible(rel, LabelConfig(camera_offset_m=-0.2))[0] == True  # noqa: E712


def test_synchronisation_window():
    records = np.arange(0.0, 1.0, 0.01)
    records = np.delete(records, [50])  # t = 0.50 missing
    index, mismatch = nearest_records(np.array([0.1033, 0.5, 0.5049, 0.4951]), records)
    np.testing.assert_allclose(records[index], [0.10, 0.49, 0.51, 0.49])
    keep = mismatch < 0.005
    assert list(keep) == [True, False, False, False]  # 0.5 is 10 ms from both neighbours; 0.5049 is 5.1 ms away


def test_detector_finds_rendered_robots_where_they_are():
    cam = OnboardCamera()
    model = CameraModel(robot_radius_m=0.125)
    pose = np.array([0.5, 1.5, 0.2])
    others = np.array([[1.6, 1.8, 0.0], [2.6, 0.9, 1.0]])
    image = render(cam, pose, others, 0.125, 0.15, WALLS, rng=np.random.default_rng(0))
    found = detect(image, model)
    truth = to_robot_frame(pose, others)
    assert len(found) == 2
    for (x, y), (tx, ty) in zip(found, truth, strict=True):
        assert math.hypot(x - tx, y - ty) < 0.06 * math.hypot(tx, ty)


def test_detector_sees_nothing_in_an_empty_arena():
    image = render(OnboardCamera(), np.array([2.0, 1.5, 0.0]), np.zeros((0, 3)), 0.125, 0.15, WALLS,
                   rng=np.random.default_rng(1))
    assert detect(image, CameraModel()) == []


def test_autopercep_writes_a_labelled_dataset(tmp_path):
    out = tmp_path / "ap"
    assert main(["run", "runs/experiments/autopercep.toml", "--out", str(out), "--quiet", "--runs", "1",
                 "--set", "duration_s=3", "--jobs", "1"]) == 0
    labels = pd.read_csv(out / "datasets/0000/labels.csv")
    stats = json.loads((out / "datasets/0000/stats.json").read_text())
    runs = pd.read_csv(out / "runs.csv")
    assert stats["frames"] == 5 * 30  # 5 robots, 3 s at 30 fps, every 3rd stored
    assert len(labels) == stats["kept"] == runs.frames_kept[0] > 0.8 * stats["frames"]
    assert (labels.mismatch_ms < 5).all() and (labels.visible <= 4).all()
    assert all((out / "datasets/0000" / name).exists() for name in labels.image)
    assert sum(stats["label_counts"].values()) == stats["kept"]


def test_leader_follower_keeps_the_chain(tmp_path):
    assert main(["run", "runs/experiments/leader_follower.toml", "--out", str(tmp_path / "lf2"), "--quiet",
                 "--set", "duration_s=30", "--set", "params.warmup_s=5", "--set", "replicates=1",
                 "--jobs", "2"]) == 0
    robots = pd.read_csv(tmp_path / "lf2/robots.csv")
    followers = robots[robots.role == "follower"]
    assert len(followers) == 3  # one follower with 2 robots, two with 3
    assert (followers.lost_fraction < 0.05).all()
    assert (followers.gap_max_error_m < 0.6).all()  # nobody lost the robot ahead
    assert (followers.detection_bearing_error_deg < 3).all()


@pytest.mark.parametrize("edit, field", [("params.follow_distance_m=-1", "params.follow_distance_m"),
                                         ("params.circle_radius_m=3", "params.circle_radius_m")])
def test_bad_leader_follower_params_are_one_line_errors(tmp_path, capsys, edit, field):
    out = tmp_path / "bad"
    assert main(["run", "runs/experiments/leader_follower.toml", "--out", str(out), "--set", edit]) == 2
    assert field in capsys.readouterr().err and not out.exists()
