"""The SwisTrack substitute: image pipeline accuracy, packets, the analytic model, the TCP output."""

import dataclasses
import math
import socket
import time

import numpy as np
import pytest

from agents.position_wire import DEFAULT_LAYOUT, PacketLayout, PositionPacket
from testbed.placement import random_poses
from tracker.camera import Camera, Scene, render
from tracker.frames import Track, TrackerFrame
from tracker.model import AnalyticTracker, AnalyticTrackerParams
from tracker.pipeline import Pipeline, PipelineConfig
from tracker.swistrack import SwisTrackServer, checksum, nmea, parse

TABLE = (-0.1, -0.1, 1.6, 1.0)


def scene(marker="disc"):
    return Scene(table_m=TABLE, area_m=(1.5, 0.9), marker=marker)


def pipeline_rms(camera, marker, trials=4, seed=1):
    rng = np.random.default_rng(seed)
    pipe = Pipeline(camera, scene(marker))  # 64 tracks, but the 10 seeded are the tracks
    errors, headings, missing = [], [], 0
    for _ in range(trials):
        poses = np.array(random_poses(10, (0, 0, 1.5, 0.9), 0.0355, rng, clearance_m=0.02))
        pipe.tracks.clear()
        pipe.seed({i: (p[0], p[1]) for i, p in enumerate(poses)})
        frame = pipe.process(render(camera, scene(marker), poses, rng), 0.0)
        found = {t.track_id: t for t in frame.tracks}
        for i, (x, y, h) in enumerate(poses):
            if i not in found:
                missing += 1
                continue
            errors.append((found[i].x_m - x) ** 2 + (found[i].y_m - y) ** 2)
            if found[i].heading_rad is not None:
                headings.append(abs(math.remainder(found[i].heading_rad - h, math.tau)))
    return math.sqrt(np.mean(errors)), headings, missing


@pytest.mark.parametrize("marker, camera", [
    ("disc", Camera()),
    ("patches", Camera()),
    ("aruco", Camera(width_px=1280, height_px=960)),
    ("disc", Camera(distortion=(-0.15, 0.05, 0.0, 0.0, 0.0))),
    ("disc", Camera(position_m=(-0.6, -0.5, 1.6), hfov_deg=60.0)),  # tilted, corner-mounted
], ids=["disc", "patches", "aruco", "distorted", "corner"])
def test_pipeline_within_5_mm_rms_of_ground_truth(marker, camera):
    rms, headings, missing = pipeline_rms(camera, marker)
    assert missing == 0
    assert rms < 0.005
    if marker in ("patches", "aruco"):
        assert len(headings) == 40 and max(headings) < math.radians(5)


def test_calibration_at_floor_height_shows_parallax():
    """Why we calibrate at marker height: at the floor, robots near the corners are centimetres off."""
    from tracker.calibration import Calibration

    camera = Camera()
    floor = Calibration.for_camera(camera, TABLE, 0.0)
    corner = np.array([[1.45, 0.85, 0.05]])
    seen = floor.to_world(camera.project(corner))[0]
    assert math.dist(seen, corner[0, :2]) > 0.01


def test_touching_robots_merge_and_come_back_under_their_own_ids():
    """SwisTrack's tracking: while two robots touch, one of them is missing (its track waits where it was
    last seen); once they part, each has its own id again, and no id beyond the robots' ever appears."""
    camera = Camera()
    pipe = Pipeline(camera, scene(), config=PipelineConfig(max_tracks=3))
    poses = np.array([[0.5, 0.45, 0.0], [0.5 + 0.071, 0.45, 0.0], [1.0, 0.45, 0.0]])
    pipe.seed({i: (p[0], p[1]) for i, p in enumerate(poses)})
    touching = [pipe.process(render(camera, scene(), poses, np.random.default_rng(k)), k * 0.1) for k in range(15)]
    assert all(f.events["merged"] == 1 and f.events["unclaimed"] == 0 for f in touching)
    held = {t.track_id for t in touching[0].tracks}
    assert len(held) == 2 and 2 in held and all({t.track_id for t in f.tracks} == held for f in touching)
    parted = poses.copy()
    parted[1, 0] += 0.01
    frames = [pipe.process(render(camera, scene(), parted, np.random.default_rng(k)), k * 0.1) for k in range(15, 18)]
    for frame in frames:
        found = {t.track_id: t for t in frame.tracks}
        assert sorted(found) == [0, 1, 2] and not frame.events["merged"]
        for i, (x, y, _) in enumerate(parted):
            assert math.dist((found[i].x_m, found[i].y_m), (x, y)) < 0.005


def test_open_tracking_drops_a_lost_track_and_opens_a_new_id():
    """The alternative: a track unseen for ``max_lost_frames`` is dropped, and its robot comes back new."""
    camera = Camera()
    pipe = Pipeline(camera, scene(), config=PipelineConfig(tracking="open"))
    poses = np.array([[0.5, 0.45, 0.0], [0.5 + 0.071, 0.45, 0.0], [1.0, 0.45, 0.0]])
    pipe.seed({i: (p[0], p[1]) for i, p in enumerate(poses)})
    frames = [pipe.process(render(camera, scene(), poses, np.random.default_rng(k)), k * 0.1) for k in range(15)]
    assert all(f.events["merged"] == 1 for f in frames)
    ids = {t.track_id for t in frames[-1].tracks}
    assert 2 in ids and len(ids) == 2  # one of the touching pair lost its track
    assert sum(f.events["lost_tracks"] for f in frames) == 1
    far = poses.copy()
    far[1, 0] += 0.1  # parted beyond max_distance_m of its dropped track
    frame = pipe.process(render(camera, scene(), far, np.random.default_rng(15)), 1.5)
    assert frame.events["new_tracks"] == 1 and max(t.track_id for t in frame.tracks) == 3


def test_position_packet_round_trip_and_limits():
    positions = tuple((0.1 * k, 0.09 * k) for k in range(10))
    packet = PositionPacket(3, (*positions[:4], None, *positions[5:]))
    payload = packet.encode()
    assert len(payload) == DEFAULT_LAYOUT.size_bytes(10) <= 28
    decoded = PositionPacket.decode(payload)
    assert decoded.sequence == 3 and decoded.positions[4] is None
    for a, b in zip(decoded.positions, packet.positions, strict=True):
        if b is not None:
            assert abs(a[0] - b[0]) <= 0.005 + 1e-9 and abs(a[1] - b[1]) <= 0.005 + 1e-9
    with pytest.raises(ValueError, match="outside the packet's range"):
        PositionPacket(0, ((2.0, 0.5),)).encode()
    with pytest.raises(ValueError, match="outside"):
        PositionPacket(0, ((0.5, -0.2),)).encode()
    for bad in (b"", b"\xa5\x01\x0a", payload[:-1], payload + b"\x00"):
        with pytest.raises(ValueError):
            PositionPacket.decode(bad)


def reference_decode(payload: bytes, layout: PacketLayout) -> tuple:
    """A well-formed packet's fields as the decoder first read them, robot by robot from the whole bit string."""
    n, bx, by = payload[2], *layout.bits
    mask = int.from_bytes(payload[4:4 + (n + 7) // 8], "little")
    bits = int.from_bytes(payload[4 + (n + 7) // 8:], "little")
    positions = []
    for i in range(n):
        word = bits >> (i * (bx + by))
        qx, qy = word & (2**bx - 1), (word >> bx) & (2**by - 1)
        positions.append((round(layout.origin_m[0] + qx * layout.resolution_m, 9),
                          round(layout.origin_m[1] + qy * layout.resolution_m, 9)) if mask >> i & 1 else None)
    return payload[1], tuple(positions), payload[3]


def test_position_packets_decode_as_the_reference_decodes_them():
    rng = np.random.default_rng(8)
    for trial in range(300):
        layout = PacketLayout.around((float(rng.uniform(0.2, 3.0)), float(rng.uniform(0.2, 3.0))),
                                     float(rng.choice([0.005, 0.01, 0.02])), float(rng.uniform(0.0, 0.2)))
        n = int(rng.integers(0, 40))
        payload = bytes([0xA5, trial % 256, n, trial % 7]) + rng.integers(0, 256, layout.size_bytes(n) - 4,
                                                                           dtype=np.uint8).tobytes()
        packet = PositionPacket.decode(payload, layout)  # (any bits are a packet: what the air delivers)
        assert (packet.sequence, packet.positions, packet.command) == reference_decode(payload, layout)


def test_a_payload_heard_again_decodes_as_it_did_the_first_time_in_each_layout():
    """Robots that hear the same frame share one decode: keyed on the bytes and the layout, so the same bytes
    read in another layout are decoded in that one, and a payload handed as a bytearray is the same packet."""
    rng = np.random.default_rng(9)
    layouts = [PacketLayout.around((1.5, 0.9), 0.01, 0.1), PacketLayout.around((1.5, 0.9), 0.005, 0.1),
               PacketLayout.around((3.0, 2.0), 0.01, 0.0)]
    payloads = []
    for trial in range(40):
        n = int(rng.integers(1, 12))
        body = rng.integers(0, 256, layouts[0].size_bytes(n) - 4, dtype=np.uint8).tobytes()
        payloads.append(bytes([0xA5, trial, n, trial % 3]) + body)
    for _ in range(3):  # heard again and again, in turn with other payloads and in other layouts
        for payload in payloads:
            for layout in layouts:
                if len(payload) != layout.size_bytes(payload[2]):
                    with pytest.raises(ValueError):
                        PositionPacket.decode(bytearray(payload), layout)
                    continue
                packet = PositionPacket.decode(payload, layout)
                assert (packet.sequence, packet.positions, packet.command) == reference_decode(payload, layout)
                assert PositionPacket.decode(bytearray(payload), layout) == packet


def test_packet_layout_bits_follow_resolution():
    assert DEFAULT_LAYOUT.bits == (8, 7)
    fine = PacketLayout(resolution_m=0.005)
    assert fine.bits == (9, 8) and fine.size_bytes(10) > DEFAULT_LAYOUT.size_bytes(10)


def test_packets_decode_without_the_simulator():
    import subprocess
    import sys
    code = "import sys, agents.position_wire; print(' '.join(m for m in ('cv2','simpy','pymunk') if m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == ""


@pytest.mark.parametrize("args, kwargs", [
    ((3, 0.5, 0.25), {}),
    ((3, 0.5, 0.25, 1.25, 150.0, True), {}),
    ((0,), dict(x_m=1.0, y_m=2.0, merged=True)),
])
def test_a_track_equals_the_frozen_dataclass_it_stands_for(args, kwargs):
    """``Track``'s own ``__init__`` (one dict update) makes what the dataclass's would: the same fields in the
    same order, the same defaults; equal, hashable, frozen; and it refuses what the dataclass refuses."""
    twin = dataclasses.make_dataclass("Track", [(f.name, f.type, f) for f in dataclasses.fields(Track)],
                                      frozen=True)
    made = Track(*args, **kwargs)
    assert list(made.__dict__.items()) == list(twin(*args, **kwargs).__dict__.items())
    assert made == Track(*args, **kwargs) and hash(made) == hash(Track(*args, **kwargs))
    assert dataclasses.replace(made, x_m=9.0) == Track(**{**made.__dict__, "x_m": 9.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.x_m = 0.0
    with pytest.raises(TypeError):
        Track(1, 0.0)
    with pytest.raises(TypeError):
        Track(1, 0.0, 0.0, area=3.0)


def test_analytic_model_error_dropout_and_contact():
    params = AnalyticTrackerParams(position_sigma_m=0.003, dropout_prob=0.1, contact_dropout_prob=1.0)
    model = AnalyticTracker(params, np.random.default_rng(0))
    poses = np.array([[0.2, 0.2, 0.0], [0.5, 0.5, 0.0], [0.5 + 0.07, 0.5, 0.0]])
    frames = [model.frame(k * 0.1, poses) for k in range(2000)]
    errors = [t.x_m - 0.2 for f in frames for t in f.tracks if t.track_id == 0]
    assert np.std(errors) == pytest.approx(0.003, rel=0.1)
    assert len(errors) / 2000 == pytest.approx(0.9, abs=0.03)
    assert not any(t.track_id in (1, 2) for f in frames for t in f.tracks)


def reference_frame(model: AnalyticTracker, t_s: float, poses: np.ndarray, visible: np.ndarray | None) -> TrackerFrame:
    """The analytic frame written plainly in numpy, as it was before it moved its per-robot choices to lists."""
    p = model.params
    n = len(poses)
    d = np.hypot(poses[:, None, 0] - poses[None, :, 0], poses[:, None, 1] - poses[None, :, 1])
    np.fill_diagonal(d, np.inf)
    touching = d.min(axis=1, initial=np.inf) < p.contact_distance_m
    drop = model.rng.random(n) < np.where(touching, p.contact_dropout_prob, p.dropout_prob)
    error = model.rng.normal(0.0, p.position_sigma_m, (n, 2))
    heading_error = model.rng.normal(0.0, p.heading_sigma_rad, n)
    keep = ~drop if visible is None else ~drop & visible
    tracks = tuple(Track(int(i), float(poses[i, 0] + error[i, 0]), float(poses[i, 1] + error[i, 1]),
                         float(poses[i, 2] + heading_error[i]) if p.heading else None, merged=bool(touching[i]))
                   for i in np.flatnonzero(keep))
    frame = TrackerFrame(t_s, model.frame_number, tracks, {"dropped": int(drop.sum()), "touching": int(touching.sum())})
    model.frame_number += 1
    return frame


def test_analytic_frames_equal_the_plain_numpy_reference():
    rng = np.random.default_rng(5)
    for trial in range(400):
        n = int(rng.integers(1, 14))
        poses = rng.uniform(0, 0.3 if trial % 2 else 1.0, (n, 3))  # the small table: many robots touch
        params = AnalyticTrackerParams(dropout_prob=float(rng.uniform(0, 0.5)),
                                       contact_dropout_prob=float(rng.uniform(0, 1)), heading=trial % 3 == 0)
        visible = None if trial % 4 else rng.random(n) < 0.8
        seed = int(rng.integers(1 << 30))
        ours = AnalyticTracker(params, np.random.default_rng(seed))
        reference = AnalyticTracker(params, np.random.default_rng(seed))
        for k in range(3):
            frame, expected = ours.frame(0.1 * k, poses, visible), reference_frame(reference, 0.1 * k, poses, visible)
            assert frame == expected and repr(frame) == repr(expected)  # (repr: the same types, -0.0 included)


def test_an_analytic_frame_made_later_is_the_frame_made_at_capture():
    """``capture`` takes the draws at once and keeps its own copy of the poses: the frame it makes later, after
    the caller's array and the generator moved on, is ``frame``'s, and the generator is where ``frame`` leaves it."""
    params = AnalyticTrackerParams(position_sigma_m=0.003, dropout_prob=0.3, contact_dropout_prob=0.9)
    poses = np.array([[0.2, 0.2, 0.1], [0.5, 0.5, 0.0], [0.55, 0.5, 2.0], [1.0, 0.7, -1.0]])
    now, later = AnalyticTracker(params, np.random.default_rng(5)), AnalyticTracker(params, np.random.default_rng(5))
    for k in range(50):
        shown = np.array([True, k % 3 != 0, True, k % 2 == 0])
        expected = now.frame(0.1 * k, poses, shown)
        make = later.capture(0.1 * k, poses, shown)
        poses[:, :2] += 0.01  # the caller's arrays change before the frame is made
        shown[:] = True
        assert make() == expected
        assert later.rng.random() == now.rng.random()


def test_analytic_model_calibrated_from_the_pipeline_reproduces_its_error(tmp_path):
    from runs.tracker_calibration import analytic_errors, calibrate, load_truth

    errors, params = calibrate(None, tmp_path)
    assert errors.frames == 601 and errors.rms_error_m < 0.005
    truth, times, _ = load_truth(tmp_path / "run", "0000")
    model = analytic_errors(truth, times, AnalyticTrackerParams(**params), seed=3)
    assert model.rms_error_m == pytest.approx(errors.rms_error_m, rel=0.2)
    assert (tmp_path / "tracker_model.toml").exists()
    assert AnalyticTrackerParams().with_file(tmp_path / "tracker_model.toml").position_sigma_m == params[
        "position_sigma_m"]


def test_calibrate_cli_ends_with_key_values(tmp_path, capsys):
    from runs.cli import main
    run = tmp_path / "run"
    spec = tmp_path / "s.toml"
    spec.write_text('scenario = "avoid"\nseed = 2\nduration_s = 5.0\n[params]\nrobots = 4\n')
    assert main(["run", str(spec), "--out", str(run), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["tracker", "calibrate", "--run", str(run), "--out", str(tmp_path / "cal")]) == 0
    captured = capsys.readouterr()
    last = captured.out.strip().splitlines()[-1]
    values = dict(item.split("=") for item in last.split())
    assert float(values["rms_error_m"]) < 0.005 and int(values["frames"]) == 51
    # 4 robots for 5 s rarely touch: the contact probability rests on few samples, and the command says so
    contact = int(values["contact_samples"])
    assert contact < 100 and int(values["clear_samples"]) == 51 * 4 - contact
    assert f"warning: contact_dropout_prob rests on {contact} robot-frames" in captured.err
    assert "tracker calibrate: frames: 51/51" in captured.err  # progress, as lines off a terminal
    assert main(["tracker", "calibrate", "--run", str(tmp_path / "nothing"), "--out", str(tmp_path / "x")]) == 2


def test_nmea_checksum_and_parse():
    line = nmea("PARTICLE", 3, 1.5, 2.25)
    body = line.decode()[1:].split("*")[0]
    assert line.endswith(b"\r\n") and int(line.decode().strip()[-2:], 16) == checksum(body)
    assert parse(line) == ("PARTICLE", ["3", "1.500000", "2.250000"])
    with pytest.raises(ValueError):
        parse(line.replace(b"3", b"4", 1))


def test_swistrack_tcp_client_receives_checksummed_frames():
    frame = TrackerFrame(0.5, 42, (Track(0, 0.1, 0.2, 0.3, 150.0), Track(7, 1.0, 0.8)))
    with SwisTrackServer(port=0) as server:
        assert server.sock.getsockname()[0] == "127.0.0.1"
        with socket.create_connection(("127.0.0.1", server.port), timeout=5) as client:
            for _ in range(100):
                if server.client_count():
                    break
                time.sleep(0.02)
            server.publish(frame)
            data = b""
            while data.count(b"STEP_STOP") < 1:
                data += client.recv(4096)
    messages = [parse(line) for line in data.split(b"\r\n") if line]
    assert [m[0] for m in messages] == ["STEP_START", "FRAMENUMBER", "PARTICLE", "PARTICLE", "STEP_STOP"]
    assert messages[1][1] == ["42"]
    particle = messages[2][1]
    assert particle[0] == "0" and float(particle[3]) == 0.1 and float(particle[4]) == 0.2 and len(particle) == 8
