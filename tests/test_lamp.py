"""Seed 002's table lamp end to end: Algorithm I, both schemes, the four combinations, faults."""

import hashlib
import math
import random
from pathlib import Path

import pandas as pd
import pytest

from agents.lamp import LampAgent, Slot, allocate
from runs.cli import main
from runs.configurations import load_configurations
from runs.results import read_results
from runs.scenarios.lamp import LAMP, LampParams
from runs.spec import RecordSpec, RunSpec, run_seed
from testbed.tracking import FRAME_LISTENERS

ROOT = Path(__file__).resolve().parents[1]


def lamp_run(replicate=0, duration_s=640.0, **params):
    """One run; on the generic radio unless a profile is named (these tests are about Algorithm I and the
    faults, not the channel)."""
    params.setdefault("radio_profile", "generic")
    p = LampParams(**params)
    run = RunSpec("0000", 0, "lamp", replicate, run_seed(2002, replicate), duration_s, p,
                  RecordSpec(trajectories=False))
    return LAMP.run(run)


@pytest.fixture(scope="module")
def small_protocol(tmp_path_factory):
    """Every combination under both schemes, one replicate each, on the generic (near lossless) radio."""
    out = tmp_path_factory.mktemp("lamp") / "lamp"
    assert main(["run", str(ROOT / "runs/experiments/lamp_small.toml"), "--out", str(out), "--quiet",
                 "--set", "replicates=1", "--jobs", "2", "--set", "params.radio_profile=generic"]) == 0
    return out


@pytest.fixture(scope="module")
def epuck_protocol(tmp_path_factory):
    """The same on the lamp's default radio, the calibrated e-puck board profile."""
    out = tmp_path_factory.mktemp("lamp") / "lamp_epuck"
    assert main(["run", str(ROOT / "runs/experiments/lamp_small.toml"), "--out", str(out), "--quiet",
                 "--set", "replicates=1", "--jobs", "2"]) == 0
    return out


def test_the_four_combinations_complete_under_both_schemes(small_protocol):
    runs = read_results(small_protocol)[0]
    assert len(runs) == 8
    assert set(zip(runs.scheme, runs["first"], runs["second"], strict=True)) == {
        (s, a, b) for s in ("direct", "relayed") for a in ("triangle", "circle") for b in ("triangle", "circle")}
    assert (runs.status == "ok").all()
    assert runs.class1_time_s.between(0, 300).all() and runs.class2_time_s.between(0, 300).all()
    for column in ("run_id", "scheme", "first", "second", "seed", "status", "class1_time_s", "class2_time_s"):
        assert column in runs.columns
    robots = pd.read_csv(small_protocol / "robots.csv")
    for column in ("run_id", "robot", "reception_ratio", "distance_m", "robot_collisions"):
        assert column in robots.columns
    assert len(robots) == 80 and robots.reception_ratio.between(0, 1).all()
    assert robots.groupby("run_id").is_relay.sum().isin([0, 1]).all()


def test_results_folder_matches_the_design(small_protocol):
    names = {str(p.relative_to(small_protocol)) for p in small_protocol.rglob("*") if p.is_file()
             and ".progress" not in p.parts}
    assert {"experiment.toml", "manifest.json", "runs.csv", "robots.csv"} <= names
    assert {f"trajectories/{i:04d}.csv.gz" for i in range(8)} <= names
    traj = pd.read_csv(small_protocol / "trajectories/0000.csv.gz")
    assert list(traj.columns) == ["t_s", "robot", "x_m", "y_m", "heading_rad"]


def test_lamp_notebook_runs_on_the_results(epuck_protocol, monkeypatch):
    from tests.test_notebooks import execute
    execute("lamp.ipynb", epuck_protocol, monkeypatch)
    assert (epuck_protocol / "lamp_completion.png").stat().st_size > 10_000


def test_summary_plot(epuck_protocol, tmp_path):
    assert main(["plot", str(epuck_protocol), "--out", str(tmp_path / "s.png")]) == 0
    assert (tmp_path / "s.png").stat().st_size > 10_000


def test_the_e_puck_profile_is_the_default_and_loses_packets_where_it_happens(epuck_protocol, small_protocol):
    from runs.lamp_analysis import reception_by_side

    runs = read_results(epuck_protocol)[0]
    assert (runs.radio_profile == "epuck_board").all() and (runs["radio.rx_gain_db"] < -10).all()
    robots = pd.read_csv(epuck_protocol / "robots.csv")
    for column in ("reception_random", "reception_class1", "reception_class2", "final_side",
                   "class1_mean_distance_to_basestation_m"):
        assert column in robots.columns
    assert set(runs.class1_side) == {"far"} and set(runs.class2_side) == {"near"}
    assert set(robots.final_side) <= {"near", "far"}
    side = reception_by_side(runs).set_index(["scheme", "side"])["mean"]
    assert 0.3 < side["direct", "far"] < side["direct", "near"] < 0.9  # lossy, and worse far from the corner
    # the generic channel is near lossless on the table
    generic = reception_by_side(read_results(small_protocol)[0]).set_index(["scheme", "side"])["mean"]
    assert generic["direct", "far"] > 0.99


def test_reception_by_phase_counts_each_packet_in_the_phase_its_command_byte_names():
    result = lamp_run(first="circle", second="circle", radio_profile="epuck_board", phase_timeout_s=100.0)
    for robot in result.robots:
        by_phase = [robot[f"reception_{p}"] for p in ("random", "class1", "class2")]
        assert all(0 <= r <= 1 for r in by_phase if not math.isnan(r))
    # the phases' packets add up to the run's
    sent = [result.metrics[f"packets_sent_{p}"] for p in ("random", "class1", "class2")]
    assert sum(sent) == result.metrics["packets_sent"] and all(s > 0 for s in sent[:2])
    for robot in result.robots:
        per_phase = [0 if math.isnan(robot[f"reception_{p}"]) else robot[f"reception_{p}"] * n
                     for p, n in zip(("random", "class1", "class2"), sent, strict=True)]
        assert round(sum(per_phase)) == robot["packets_received"]
    assert 0.2 < result.metrics["mean_reception_ratio"] < 0.95


def digest(folder):
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_jobs_and_resume_give_the_same_bytes(tmp_path):
    args = ["run", str(ROOT / "runs/experiments/lamp.toml"), "--quiet", "--runs", "3",
            "--set", "params.random_phase_s=10", "--set", "params.phase_timeout_s=150"]
    assert main([*args, "--out", str(tmp_path / "one"), "--jobs", "1"]) == 0
    assert main([*args, "--out", str(tmp_path / "two"), "--jobs", "2"]) == 0
    assert digest(tmp_path / "one") == digest(tmp_path / "two")
    last = sorted((tmp_path / "two/.progress").glob("*.json"))[-1]  # --runs 3 samples across the grid
    for path in (tmp_path / "two/runs.csv", tmp_path / "two/robots.csv", last):
        path.unlink()
    assert main([*args, "--out", str(tmp_path / "two"), "--jobs", "2"]) == 0
    assert (tmp_path / "one/runs.csv").read_bytes() == (tmp_path / "two/runs.csv").read_bytes()


# --- faults -----------------------------------------------------------------------------

def test_relay_dying_starves_the_others_and_handover_recovers():
    kwargs = dict(scheme="relayed", first="circle", second="circle", relay_dies_s=20.0, phase_timeout_s=150.0)
    starved = lamp_run(**kwargs)
    assert starved.status == "timeout" and starved.metrics["class1_time_s"] is None
    others = [r for r in starved.robots if not r["is_relay"]]
    # before the relay died (about 20 packets) and nothing after
    assert all(r["packets_received"] <= 21 for r in others)
    assert all(r["reception_ratio"] < 0.2 for r in others)
    # With handover the others keep receiving; the dead relay is one of the ten robots the circle
    # needs, so nine positions at most can be filled unless it died on one.
    recovered = lamp_run(handover=True, handover_s=3.0, **kwargs)
    assert all(r["packets_received"] > 100 for r in recovered.robots if r["alive"])
    assert recovered.metrics["class1_filled"] >= 8 > starved.metrics["class1_filled"]


def test_tracker_outage_and_basestation_off_withhold_packets():
    base = lamp_run(first="circle", second="circle")
    faulty = lamp_run(first="circle", second="circle", tracker_outages=((40.0, 60.0),), basestation_off=((70.0, 80.0),))
    # about 20 + 10 fewer packets for the same simulated time
    sent_rate = base.metrics["packets_sent"] / base.sim_time_s
    faulty_rate = faulty.metrics["packets_sent"] / faulty.sim_time_s
    if faulty.sim_time_s > 80:
        assert faulty.metrics["packets_sent"] <= faulty.sim_time_s - 25
    assert faulty_rate < sent_rate


def test_a_dead_robot_stops_and_the_configuration_cannot_complete():
    result = lamp_run(first="triangle", second="circle", robot_deaths=((3, 5.0),), phase_timeout_s=120.0)
    dead = result.robots[3]
    assert not dead["alive"] and dead["distance_m"] < 1.0
    assert result.status == "timeout"


@pytest.mark.parametrize("marker", ["disc", "aruco"])
def test_the_image_tracker_sees_the_marker_the_params_name(marker):
    """A disc gives positions alone, ids from nearest-neighbour tracking; an ArUco marker gives each robot's id and
    heading from the frame itself (``tracker_marker``)."""
    frames = []
    token = FRAME_LISTENERS.set((frames.append,))
    try:
        lamp_run(tracker="image", tracker_marker=marker, duration_s=1.0)
    finally:
        FRAME_LISTENERS.reset(token)
    tracks = [t for frame in frames for t in frame.tracks]
    assert len(frames) >= 9 and len(tracks) >= 8 * len(frames)
    assert {t.track_id for t in tracks} <= set(range(10))
    assert all((t.heading_rad is not None) == (marker == "aruco") for t in tracks)


# --- Algorithm I's allocation, by hand --------------------------------------------------

SLOTS = [Slot(0.0, 0.0, 0.0, 1), Slot(0.1, 0.0, 0.0, 2), Slot(-0.1, 0.0, 0.0, 2), Slot(0.0, 0.2, 0.0, 3)]


def test_allocation_fills_the_lowest_layer_first():
    # nobody placed: everyone heads for the one layer-1 position, however far
    assert allocate((0.5, 0.5), [], SLOTS, 0.03) == SLOTS[0]
    # layer 1 filled by someone else: the nearest layer-2 position
    assert allocate((0.5, 0.0), [(0.0, 0.0)], SLOTS, 0.03) == SLOTS[1]
    assert allocate((-0.5, 0.0), [(0.0, 0.0)], SLOTS, 0.03) == SLOTS[2]
    # layer 3 only once layer 2 is complete
    assert allocate((0.0, 0.5), [(0.0, 0.0), (0.1, 0.0)], SLOTS, 0.03) == SLOTS[2]
    assert allocate((0.0, 0.5), [(0.0, 0.0), (0.1, 0.0), (-0.1, 0.0)], SLOTS, 0.03) == SLOTS[3]


def test_allocation_holds_an_available_position_and_leaves_an_unavailable_one():
    # on the layer-1 position: stay
    assert allocate((0.005, 0.0), [], SLOTS, 0.03) == SLOTS[0]
    # sitting on a layer-3 position while layer 1 is open: it is not available, go to layer 1
    assert allocate((0.0, 0.2), [], SLOTS, 0.03) == SLOTS[0]
    # everything taken by others: nothing to do
    assert allocate((1.0, 1.0), [(s.x_m, s.y_m) for s in SLOTS], SLOTS, 0.03) is None


def test_allocation_breaks_a_tie_of_distances_by_the_slots_coordinates():
    """Two open slots as far from the robot: the one with the smaller x, then y (the key the nearest is taken
    by), wherever they come in the list."""
    ties = [Slot(0.1, 0.0, 0.0, 1), Slot(-0.1, 0.0, 0.0, 1), Slot(0.0, 0.1, 0.0, 1), Slot(0.0, -0.1, 0.0, 1)]
    for order in (ties, ties[::-1], ties[1:] + ties[:1]):
        assert allocate((0.0, 0.0), [], order, 0.03) == ties[1]
    rng = random.Random(2)
    for _ in range(500):  # on a grid of 1 cm, ties of distance are common
        slots = [Slot(rng.randint(-5, 5) / 100, rng.randint(-5, 5) / 100, 0.0, 1) for _ in range(6)]
        me = (rng.randint(-5, 5) / 100, rng.randint(-5, 5) / 100)
        distances = [math.dist(me, (s.x_m, s.y_m)) for s in slots]
        holding = [s for s, d in zip(slots, distances, strict=True) if d < 0.005]
        expected = holding[0] if holding else min(zip(distances, [(s.x_m, s.y_m) for s in slots], slots, strict=True),
                                                  key=lambda t: t[:2])[2]
        assert allocate(me, [], slots, 0.005) == expected


def test_a_robot_keeps_its_allocation_only_while_nothing_it_depends_on_changed(monkeypatch):
    """The agent asks ``allocate`` again only when its estimate or the open slots changed: at every tick of a
    whole run (both phases), its target is what ``allocate`` gives from scratch, and most ticks, a robot at
    rest, reuse the last answer."""
    wheels, asked, ticks = LampAgent._wheels, [], []

    def checked(self, obs):
        out = wheels(self, obs)
        slots = self.targets.get(self.command)
        if slots and self.localized:
            ticks.append(self.target)
            assert self.target == allocate((self.x, self.y), self.others, slots, self.fill_tolerance_m)
        return out

    def counted(*args, **kwargs):
        asked.append(1)
        return allocate(*args, **kwargs)
    monkeypatch.setattr(LampAgent, "_wheels", checked)
    monkeypatch.setattr("agents.lamp.allocate", counted)
    result = lamp_run(first="circle", second="triangle", random_phase_s=5.0, phase_timeout_s=120.0)
    assert result.metrics["class2_time_s"] > 0 and len(ticks) > 5000
    assert len(asked) < 0.7 * len(ticks)


def test_shipped_configurations_have_ten_layered_positions():
    shapes = load_configurations()
    for name in ("triangle", "circle"):
        slots = shapes[name]
        assert len(slots) == 10
        layers = sorted({s[3] for s in slots})
        assert layers[0] == 1
        gaps = [math.dist(a[:2], b[:2]) for i, a in enumerate(slots) for b in slots[i + 1:]]
        assert min(gaps) > 0.071 + 0.02  # e-pucks fit with a margin


def test_bad_lamp_params_are_one_line_errors(tmp_path, capsys):
    out = tmp_path / "out"
    for setting, field in (('grid.first=["heart"]', "params.first"), ("params.relay=12", "params.relay"),
                           ("params.anchor_m=[1.4,0.45]", "params.anchor_m"),
                           ('grid.scheme=["smoke"]', "params.scheme"),
                           ("params.scheme=direct", "params.scheme")):  # swept in the grid already
        assert main(["run", str(ROOT / "runs/experiments/lamp.toml"), "--out", str(out), "--set", setting]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and field in err
        assert not out.exists()
