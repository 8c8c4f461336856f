"""Seed 003: the Observer's blobs on real OpenCV frames, the robot's camera, every behaviour transition,
the wire formats, and the experiments from the CLI."""

import math

import numpy as np
import pandas as pd
import pytest

from agents.api import AgentInfo, Observation, RxFrame
from agents.box_pusher import ALIGN, APPROACH, BACKOFF, COOP, GO_AROUND, JERK, READY, REPOSITION, SEARCH, BoxPusherAgent
from agents.box_wire import ACTIVE, INACTIVE, PUSHING, WAITING, ObserverPacket, StatusPacket
from runs.cli import main
from runs.scenarios.box_transport import BOX_TRANSPORT, MARKER_BGR, marker_squares, rectangle
from runs.spec import SpecError
from testbed.column_camera import ColumnCamera, Face, box_faces, render
from testbed.platforms import KHEPERA_IV
from tracker.observer import NoiseBank, ObserverScene, corner_camera, find_blobs, render_scene

W, H = 192, 144


def scene(box_centre, angle, robots, marker_m=0.114):
    corners = rectangle(box_centre, 0.838, 0.112, angle)
    markers = marker_squares(corners, marker_m)
    return ObserverScene((0.0, 0.0, 3.66, 3.35), tuple(map(tuple, corners)), 0.183,
                         tuple(tuple(map(tuple, m)) for m in markers),
                         tuple(map(tuple, rectangle((1.8, 3.1), 0.18, 0.17, 0))),
                         0.15, np.array(robots, float), 0.07, 0.058), markers


def test_observer_finds_markers_goal_and_robots_where_the_camera_projects_them():
    camera = corner_camera((0.0, 0.0, 3.66, 3.35), 2.9, 2.5, width_px=1920, height_px=1080, hfov_deg=70.4)
    s, markers = scene((2.0, 1.0), 0.4, [(0.8, 0.6, 0.0), (2.9, 2.5, 1.0)])
    image = render_scene(camera, s, NoiseBank(camera, np.random.default_rng(1)))
    blobs = find_blobs(image, robots=2)
    truth = camera.project(np.array([[*m.mean(axis=0), 0.183] for m in markers]))
    found = np.array(sorted(blobs.markers))
    np.testing.assert_allclose(found, truth[np.argsort(truth[:, 0])], atol=1.5)
    np.testing.assert_allclose(blobs.goal, camera.project(np.array([[1.8, 3.1, 0.15]]))[0], atol=1.5)
    for (x, y, _), seen in zip(s.robot_poses, blobs.robots, strict=True):
        np.testing.assert_allclose(seen, camera.project(np.array([[x, y, 0.058]]))[0], atol=1.5)


def test_the_whole_arena_must_be_in_the_observers_view():
    with pytest.raises(SpecError, match="observer_back_m: the Observer does not see the whole arena"):
        BOX_TRANSPORT.check(BOX_TRANSPORT.Params(observer_mount="outside_corner", observer_back_m=0.0))
    with pytest.raises(SpecError, match=r"observer_mount: from the room edge .* Arena 2; try room_corner"):
        BOX_TRANSPORT.check(BOX_TRANSPORT.Params(experiment="C", observer_mount="room_edge"))
    with pytest.raises(SpecError, match="observer_back_m: applies only with observer_mount"):
        BOX_TRANSPORT.check(BOX_TRANSPORT.Params(observer_back_m=2.5))


@pytest.mark.parametrize("experiment, mount", [("A", "room_corner"), ("A", "room_edge"), ("C", "room_corner")])
def test_the_observer_hangs_where_the_thesis_puts_it_and_is_aimed_at_the_arena(experiment, mount):
    """9.5 ft up, 4 in from the room's walls at its corner (or the middle of its lower wall), the arena
    centred in the image to a pixel and wholly in view."""
    p = BOX_TRANSPORT.Params(experiment=experiment, observer_mount=mount)
    BOX_TRANSPORT.check(p)
    camera = BOX_TRANSPORT.camera(p)
    length, width = BOX_TRANSPORT.arena_size(p)
    wall = -2.0 + 4 * 0.0254
    assert camera.position_m == pytest.approx((wall if mount == "room_corner" else length / 2, wall, 9.5 * 12 * 0.0254))
    px = camera.project(np.array([[0, 0, 0], [length, 0, 0], [length, width, 0], [0, width, 0]], float))
    assert ((px.min(axis=0) + px.max(axis=0)) / 2 == pytest.approx((959.5, 539.5), abs=1.0))
    assert ((px >= 0) & (px < (1920, 1080))).all()


def test_the_old_observer_placement_is_kept_as_an_option():
    p = BOX_TRANSPORT.Params(observer_mount="outside_corner")
    assert BOX_TRANSPORT.camera(p) == corner_camera((0.0, 0.0, 3.6576, 3.3528), 9.5 * 12 * 0.0254, 2.5,
                                                     width_px=1920, height_px=1080, hfov_deg=70.4, noise_std=2.0)


def test_the_robot_camera_blurs_edges_into_mixed_colours():
    sharp = render(ColumnCamera(noise_std=0.0), (1.0, 0.2, math.pi / 2),
                   box_faces(rectangle((1.0, 1.0), 0.838, 0.112, 0.0), 0.183, (60, 110, 150), 0.114, MARKER_BGR), [])
    blurred = render(ColumnCamera(noise_std=0.0, blur_sigma_px=0.5), (1.0, 0.2, math.pi / 2),
                     box_faces(rectangle((1.0, 1.0), 0.838, 0.112, 0.0), 0.183, (60, 110, 150), 0.114, MARKER_BGR),
                     [])
    colours = lambda image: {tuple(c) for c in image.reshape(-1, 3)}  # noqa: E731
    assert len(colours(sharp)) <= 6  # the box, its markers, floor, sky: flat colours only
    assert len(colours(blurred) - colours(sharp)) >= 3  # the same edges, mixed over about a pixel
    assert 0.8 < colour(blurred, 2) / colour(sharp, 2) <= 1.0  # the markers stay red enough to be found


def box_view(pose, box=(1.0, 1.0), angle=0.0, goal=(1.0, 2.0)):
    faces = box_faces(rectangle(box, 0.838, 0.112, angle), 0.183, (60, 110, 150), 0.114, MARKER_BGR)
    g = rectangle(goal, 0.18, 0.17, 0.0)
    faces += [Face(tuple(g[k]), tuple(g[(k + 1) % 4]), 0.15, (40, 200, 40)) for k in range(4)]
    return render(ColumnCamera(), pose, faces, [])


def colour(image, channel):
    others = [k for k in range(3) if k != channel]
    c = image[..., channel].astype(int)
    return int(((c > 140) & (c - image[..., others[0]] > 80) & (c - image[..., others[1]] > 80)).sum())


def test_robot_camera_sees_the_markers_and_the_box_hides_the_goal():
    behind = box_view((1.0, 0.2, math.pi / 2))  # looking at the box, the goal behind it
    assert colour(behind, 2) > 100 and colour(behind, 1) == 0
    clear = box_view((1.0, 0.2, math.pi / 2), box=(2.5, 1.0))  # box moved aside: the goal is in view
    assert colour(clear, 1) > 100
    end_on = box_view((0.2, 1.0, 0.0))  # facing the box's end face: all marker
    assert colour(end_on, 2) > colour(behind, 2)
    touching = box_view((1.0, 1.0 - 0.056 - 0.07 - 0.01, math.pi / 2))
    assert touching.max() == 0  # blacked out at contact


def test_wire_formats_round_trip_and_reject_garbage():
    pkt = ObserverPacket(7, (10, 20), None, (300, -5), ((1, 2), None))
    assert ObserverPacket.decode(pkt.encode()) == pkt and not pkt.complete
    assert StatusPacket.decode(StatusPacket(1, ACTIVE, 9).encode()) == StatusPacket(1, ACTIVE, 9)
    for bad in (b"", b"\xb3\x00", pkt.encode()[:-1], b"\xb4\x01\x09\x00"):
        with pytest.raises(ValueError):
            (ObserverPacket if bad[:1] == b"\xb3" else StatusPacket).decode(bad)


# --- the state machine, driven tick by tick -----------------------------------------------------------
class Driver:
    """Feeds one BoxPusherAgent made-up observations: IR, a camera image, Observer frames, peer status."""

    def __init__(self, **params):
        self.agent = BoxPusherAgent()
        self.agent.reset(AgentInfo(0, KHEPERA_IV.spec, 0.1, {"peer_id": 1, **params}, np.random.default_rng(0)))
        self.t, self.ir, self.red_col, self.rx = 0.0, [0.0] * 8, None, []
        self.peer = INACTIVE

    def frame(self, m1, m2, goal=(100, 100), me=(100, 700), seq=0):
        self.rx.append(ObserverPacket(seq, m1, m2, goal, (me, None)).encode())

    def tick(self, n=1):
        for _ in range(n):
            image = np.full((H, W, 3), 120, np.uint8)
            if self.red_col is not None:
                image[40:100, self.red_col - 10:self.red_col + 10] = MARKER_BGR
            rx = tuple(RxFrame(p, 99, -50.0, self.t) for p in self.rx)
            rx += (RxFrame(StatusPacket(1, self.peer).encode(), 1, -50.0, self.t),)
            self.rx = []
            action = self.agent.step(Observation(self.t, int(self.t * 10), tuple(self.ir), (), (0, 0), rx, image))
            self.t = round(self.t + 0.1, 6)
        return action

    @property
    def state(self):
        return self.agent.state


def docked(d):
    d.ir = [950.0, 400.0, 0, 0, 0, 0, 0, 400.0]


def test_search_to_approach_to_reposition_to_ready_then_cooperative_push():
    d = Driver()
    d.frame((100, 400), (300, 400), goal=(200, 100), me=(200, 700))  # D1 = D2: aligned; robot behind the box
    d.tick()
    assert d.state == SEARCH
    d.red_col = 150  # red on the right: the approach turns right (right wheel slower)
    d.tick()
    assert d.state == APPROACH
    left, right = d.tick().wheels
    assert left > right
    d.ir[0] = 300.0
    d.tick()
    assert d.state == REPOSITION
    docked(d)
    d.tick()
    assert d.state == READY
    d.tick(2)
    assert d.state == COOP and d.agent.status == WAITING
    d.peer = WAITING
    d.tick()
    assert d.agent.status == PUSHING and d.agent.phase == "push"
    assert d.agent.memo["push_s"] == pytest.approx(min(6.0, max(4.0, 0.02 * math.dist((100, 400), (200, 100)))))
    d.peer = PUSHING
    d.tick(60)
    assert d.agent.phase == "settle" and d.agent.status == INACTIVE
    d.tick(3)  # a frame taken after the push has settled
    d.frame((100, 300), (300, 300), goal=(200, 100), me=(200, 600))  # closer, still aligned: push again
    d.peer = INACTIVE
    d.tick()
    assert d.state == COOP and d.agent.phase == "wait"
    d.tick(int(d.agent.p.wait_timeout_s * 10) + 5)  # the peer never gets ready: back off
    assert d.state in (BACKOFF, APPROACH)


def test_misaligned_box_is_aligned_and_a_worsening_push_yields_to_the_peer():
    d = Driver()
    d.frame((100, 400), (300, 300), goal=(200, 100), me=(200, 700))
    docked(d)
    d.agent.go(READY, 0.0)
    d.tick()
    assert d.state == ALIGN
    d.tick()
    assert d.agent.status == ACTIVE and d.agent.phase == "push"
    d.tick(25)
    assert d.agent.phase == "settle"
    d.tick(3)
    d.frame((100, 430), (300, 300), goal=(200, 100), me=(200, 700))  # delta grew: wrong side of the box
    d.tick()
    assert d.agent.phase == "yield" and d.agent.status == INACTIVE
    d.tick(45)
    assert d.state in (READY, COOP, ALIGN)


def test_a_robot_waits_while_its_peer_aligns():
    d = Driver()
    d.frame((100, 400), (300, 300), goal=(200, 100), me=(200, 700))
    d.peer = ACTIVE
    docked(d)
    d.agent.go(READY, 0.0)
    d.tick(3)
    assert d.state == ALIGN and d.agent.phase == "wait" and d.agent.status == INACTIVE
    d.ir[0] = 300.0  # the box moved away from this robot
    d.tick()
    assert d.state == BACKOFF


def test_three_backoffs_in_a_row_jerk_first():
    d = Driver()
    for _ in range(2):
        d.agent.go(BACKOFF, d.t)
        d.tick(12)
        assert d.state == SEARCH
    d.agent.go(BACKOFF, d.t)
    d.tick()
    assert d.state == JERK
    wheels = [d.tick().wheels for _ in range(10)]
    assert any(w[0] > 0 > w[1] for w in wheels) and any(w[0] < 0 < w[1] for w in wheels)
    d.tick(20)
    assert d.state in (SEARCH, APPROACH) and d.agent.backoffs_in_row == 0


def test_wrong_side_goes_around_the_box():
    d = Driver()
    d.frame((100, 400), (300, 400), goal=(200, 100), me=(200, 200))  # between the box and the goal
    d.tick()
    d.red_col = 96
    d.tick()
    assert d.state == GO_AROUND
    d.frame((100, 400), (300, 400), goal=(200, 100), me=(200, 700))  # now behind it
    d.tick(25)
    assert d.state in (SEARCH, APPROACH)


def test_malformed_frames_are_counted_not_fatal():
    d = Driver()
    d.rx += [b"\xb3\x01", b"\xb4\x00\x07\x00", b"junk"]
    d.tick()
    assert d.agent.malformed == 3


def test_experiment_a_runs_from_the_cli_and_repeats_byte_for_byte(tmp_path):
    args = ["--runs", "2", "--set", "duration_s=25", "--quiet"]
    for name, jobs in (("one", "1"), ("two", "2")):  # in this process, then in two worker processes
        assert main(["run", "runs/experiments/box_a.toml", "--out", str(tmp_path / name), *args, "--jobs", jobs]) == 0
    runs = pd.read_csv(tmp_path / "one/runs.csv")
    assert {"path_efficiency", "completion_time_s", "angular_displacement_deg",
            "cumulative_angular_displacement_deg", "final_distance_m"} <= set(runs.columns)
    assert (runs.start_distance_m - runs.final_distance_m > 0.5).all()  # pushed towards the goal
    for f in ("runs.csv", "robots.csv", "trajectories/0000.csv.gz", "trajectories/0001.csv.gz"):
        assert (tmp_path / "one" / f).read_bytes() == (tmp_path / "two" / f).read_bytes()
    traj = pd.read_csv(tmp_path / "one/trajectories/0000.csv.gz")
    assert (traj.robot == -1).any()  # the box
    assert main(["plot", str(tmp_path / "one"), "--out", str(tmp_path / "paths.png")]) == 0
    assert (tmp_path / "paths.png").stat().st_size > 10_000


def test_parameter_study_and_bad_limits(tmp_path, capsys):
    assert main(["run", "runs/experiments/box_params.toml", "--out", str(tmp_path / "p"), "--runs", "1",
                 "--set", "duration_s=5", "--quiet", "--jobs", "1"]) == 0
    assert main(["run", "runs/experiments/box_b.toml", "--out", str(tmp_path / "bad"),
                 "--set", "params.push_limits_s=[8, 5]"]) == 2
    assert "params.push_limits_s" in capsys.readouterr().err and not (tmp_path / "bad").exists()
