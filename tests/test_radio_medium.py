"""The array medium against the reference medium (one receiver at a time): the same fates, bit for bit."""

from dataclasses import replace

import numpy as np
import pytest
import simpy

from radio.config import RadioConfig
from radio.mac import BROADCAST
from radio.network import RadioNetwork
from testbed.rng import Streams


def traffic(medium: str, config: RadioConfig, n: int, area_m: float, record: bool, seed: int = 3,
            unicast: bool = False, duration_s: float = 1.0, disabled: tuple[int, ...] = (),
            grid_min_nodes: int | None = None, raw: list | None = None, probe=None):
    """``n`` nodes on a square, each sending 20-byte frames at random times, some to a neighbour.

    ``grid_min_nodes``: the positions come from a position table (as the world gives them) and, from this
    many nodes, the array medium finds receivers with its cell grid. ``raw``: gets every fate and frame the
    medium hands over, with its floats unrounded. ``probe(env, net)``: a process run beside the traffic."""
    env = simpy.Environment()
    net = RadioNetwork(env, config, Streams(seed).get, record=record, medium=medium)
    if raw is not None:
        _keep_raw(net.medium, raw)
    rng = np.random.default_rng(seed)
    positions = np.column_stack([rng.uniform(0, area_m, (n, 2)), np.full(n, 0.05)])
    for i, p in enumerate(positions):
        net.add_node(i, tuple(p), in_table=grid_min_nodes is not None)
    if grid_min_nodes is not None:
        net.use_position_table(lambda: positions)
        if medium == "array":
            net.medium.grid_min_nodes = grid_min_nodes
    received = []
    for i in disabled:
        env.process(_switch_off(env, net, i, duration_s / 2))
    net.on_receive = lambda node, payload, source, rssi, t: received.append((node, source, rssi, round(t, 9)))
    sends = sorted((float(t), int(i)) for t, i in zip(rng.uniform(0, duration_s, 12 * n), rng.integers(0, n, 12 * n),
                                                      strict=True))

    def sender():
        for t, i in sends:
            yield env.timeout(t - env.now)
            destination = (i + 1) % n if unicast and i % 2 else BROADCAST
            net.send(i, bytes(20), destination)
    env.process(sender())
    if probe is not None:
        env.process(probe(env, net))
    env.run(duration_s + 0.1)
    fates = {i: dict(net.counters[i].fates) for i in range(n)}
    return net.messages, fates, received, dict(net.fates)


def _keep_raw(medium, raw: list) -> None:
    def wrap(name):
        handed = getattr(medium, name)
        if handed is None:
            return

        def kept(*args):
            raw.append((name, env_now(), *(a.tobytes() if isinstance(a, np.ndarray) else a for a in args[1:]),
                        args[0].frame_id))
            handed(*args)
        setattr(medium, name, kept)
    env_now = lambda: medium.env.now  # noqa: E731
    for name in ("on_fate", "on_fates", "on_frames"):
        wrap(name)
    handed_frame = medium.on_frame

    def frame(receiver, f, rssi, sinr):
        raw.append(("on_frame", medium.env.now, receiver, f.frame_id, rssi, sinr))
        handed_frame(receiver, f, rssi, sinr)
    medium.on_frame = frame


def _switch_off(env, net, node, t_s):
    yield env.timeout(t_s)
    net.set_enabled(node, False)


CASES = {
    "host_drops_and_a_switched_off_node": (RadioConfig(rx_host_drop_prob=0.2, tx_host_drop_prob=0.1), 12, 1.5,
                                           {"disabled": (3,)}),
    "table_storm": (RadioConfig(), 12, 1.5, {}),
    "unicast_acks": (RadioConfig(mac="csma"), 10, 2.0, {"unicast": True}),
    "capture": (RadioConfig(capture=True, shadowing_sigma_db=6.0), 14, 3.0, {}),
    "cc2420_curve": (RadioConfig(error_model="cc2420", tx_power_dbm=-25.0), 12, 25.0, {}),
    "spread_low_power_fading_boards": (RadioConfig(tx_power_dbm=-25.0, fading_sigma_db=3.0, board_sigma_db=2.0),
                                       40, 60.0, {}),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_array_medium_gives_the_reference_fates(case):
    config, n, area, extra = CASES[case]
    reference = traffic("reference", config, n, area, record=True, **extra)
    array = traffic("array", config, n, area, record=True, **extra)
    assert array == reference
    messages, _, received, _ = reference
    kinds = {m[8] for m in messages}
    assert len(received) > 20 and "received" in kinds and kinds & {"noise", "collision"}


CROWD = (RadioConfig(tx_power_dbm=-25.0), 300, 40.0, {"duration_s": 0.05})
"""About twenty frames on the air at once, most of them hidden from each other (carrier sense reaches 1.5 m,
the cutoff 19 m): signal sums of many terms, whose order shows in the last bits."""


GAINS_ON_THE_GRID = (RadioConfig(tx_power_dbm=-25.0, rx_gain_db=-3.0, fading_sigma_db=2.0, board_sigma_db=1.5),
                     160, 30.0, {"duration_s": 0.1, "grid_min_nodes": 1})
"""Receive gains, fading and board offsets on the cell grid, with each sender's links kept around it."""


@pytest.mark.parametrize("record", [True, False])
@pytest.mark.parametrize("case", [*sorted(set(CASES) - {"cc2420_curve"}), "crowd", "gains_on_the_grid"])
def test_the_compiled_air_gives_numpys_floats_bit_for_bit(case, record, monkeypatch):
    """``radio.air_compiled`` (signal sums, SINR segments, BER, fates) against the medium's numpy path: every
    fate and frame the medium hands over, its RSSI and its SINR unrounded, and every count."""
    from radio import air_compiled

    config, n, area, extra = {"crowd": CROWD, "gains_on_the_grid": GAINS_ON_THE_GRID}.get(case) or CASES[case]
    monkeypatch.setattr("radio.medium.LINK_ROWS_MAX", 1)  # links kept around each sender (on the grid)
    runs = []
    for compiled in (True, False):
        monkeypatch.setattr(air_compiled, "enabled", compiled)
        raw = []
        runs.append((traffic("array", config, n, area, record=record, raw=raw, **extra), raw))
    (compiled_run, compiled_raw), (numpy_run, numpy_raw) = runs
    assert compiled_raw == numpy_raw and compiled_run == numpy_run
    assert len(compiled_raw) > 50


ARRIVALS = {
    "crowd_on_the_grid": (RadioConfig(tx_power_dbm=-25.0), 300, 40.0, {"duration_s": 0.1, "grid_min_nodes": 1}),
    "capture_links_by_row": (RadioConfig(capture=True, shadowing_sigma_db=6.0), 14, 3.0, {}),
    "unicast_acks": (RadioConfig(mac="csma"), 10, 2.0, {"unicast": True}),
}
"""The one-call arrival's cases: links kept near each sender on the grid, and a row of links per sender."""


@pytest.mark.parametrize("case", sorted(ARRIVALS))
def test_the_one_call_arrival_gives_the_floats_of_its_steps_and_of_numpy(case, monkeypatch):
    """``air_compiled.arrive`` (links, heard, begin in one call, ``Medium._arrive``) against the same steps one
    call each and against the numpy path: every fate and frame handed over, unrounded, and every count."""
    from radio import air_compiled
    from radio.medium import Medium

    config, n, area, extra = ARRIVALS[case]
    if case == "crowd_on_the_grid":
        monkeypatch.setattr("radio.medium.LINK_ROWS_MAX", 1)  # links kept around each sender
    arrivals = []
    one_call = Medium._arrive

    def counted(self, tx, rows, d_m):
        done = one_call(self, tx, rows, d_m)
        arrivals.append(done)
        return done
    runs = []
    for compiled, fused in ((True, True), (True, False), (False, False)):
        monkeypatch.setattr(air_compiled, "enabled", compiled)
        monkeypatch.setattr(Medium, "_arrive", counted if fused else lambda *args: False)
        raw = []
        runs.append((traffic("array", config, n, area, record=False, raw=raw, **extra), raw))
    assert runs[0] == runs[1] == runs[2] and len(runs[0][1]) > 50
    assert len(arrivals) > 100 and all(arrivals)  # every frame arrived in one call (a first one drew its links)
    fates = runs[0][0][3]
    assert fates.get(("data", "collision"), 0) + fates.get(("data", "busy"), 0) > 10


def test_the_compiled_channel_energy_is_numpys_bit_for_bit():
    """Carrier sense's energy at every node, every 0.2 ms of the crowd, compiled and through the numpy path
    (the same medium, so the same frames on the air): a sum's order would not show in the fates."""
    config, n, area, extra = CROWD
    compared = []

    def probe(env, net):
        medium = net.medium
        assert medium.compiled
        while True:
            yield env.timeout(2e-4)
            compiled = [medium.energy_dbm(i) for i in range(n)]
            medium.compiled = False
            compared.append((compiled, [medium.energy_dbm(i) for i in range(n)], len(medium.active)))
            medium.compiled = True
    traffic("array", config, n, area, record=False, probe=probe, **extra)
    assert all(compiled == numpy for compiled, numpy, _ in compared)
    assert max(on_air for _, _, on_air in compared) >= 10


def test_the_compiled_air_runs_where_it_gives_numpys_floats():
    from radio import air_compiled

    env = simpy.Environment()
    assert air_compiled.equals_numpy()  # numpy's exp, log10 and log1p are the C library's on this machine
    assert RadioNetwork(env, RadioConfig(), Streams(1).get).medium.compiled
    assert not RadioNetwork(env, RadioConfig(error_model="cc2420"), Streams(1).get).medium.compiled


@pytest.mark.parametrize("case", ["spread_low_power_fading_boards", "capture", "table_storm", "unicast_acks"])
def test_the_cell_grid_finds_the_receivers_the_scan_finds(case, monkeypatch):
    """With the grid, signal sums that visit only the transmissions near (from 1 on the air), and links kept
    per sender around it (from 1 node)."""
    monkeypatch.setattr("radio.medium.AIR_NEAR_MIN", 1)
    monkeypatch.setattr("radio.medium.LINK_ROWS_MAX", 1)
    monkeypatch.setattr("radio.air_compiled.enabled", False)  # AirNear serves the numpy path only
    config, n, area, extra = CASES[case]
    reference = traffic("reference", config, n, area, record=True, grid_min_nodes=1, **extra)
    array = traffic("array", config, n, area, record=True, grid_min_nodes=1, **extra)
    assert array == reference


@pytest.mark.parametrize(("air_near_min", "compiled"), [(1, False), (10**9, True)])
def test_the_cell_grid_on_a_field_where_each_frame_reaches_a_few(air_near_min, compiled, monkeypatch):
    """600 nodes at -25 dBm on 120 x 120 m: the cutoff range (19 m) is a small part of the field; the
    signal sums visit the transmissions near (numpy), or all of them (compiled)."""
    monkeypatch.setattr("radio.medium.AIR_NEAR_MIN", air_near_min)
    monkeypatch.setattr("radio.air_compiled.enabled", compiled)
    monkeypatch.setattr("radio.medium.LINK_ROWS_MAX", 1)
    config = RadioConfig(tx_power_dbm=-25.0)
    reference = traffic("reference", config, 600, 120.0, record=True, duration_s=0.2, grid_min_nodes=1)
    array = traffic("array", config, 600, 120.0, record=True, duration_s=0.2, grid_min_nodes=1)
    assert array == reference
    heard = [m for m in reference[0] if m[8] == "received"]
    assert 1000 < len(heard) < 600 * 2.4 * 200  # each of 1,440 frames reached some, never most, of 600


@pytest.mark.parametrize("case", sorted(CASES))
def test_counting_in_bulk_gives_the_counts_of_logging_one_by_one(case):
    config, n, area, extra = CASES[case]
    logged = traffic("array", config, n, area, record=True, **extra)
    bulk = traffic("array", config, n, area, record=False, **extra)
    assert bulk[1:] == logged[1:] and bulk[0] == []


def test_the_cases_exercise_every_fate_on_the_air():
    seen = set()
    for case in CASES.values():
        config, n, area, extra = case
        seen |= {m[8] for m in traffic("array", config, n, area, record=True, **extra)[0]}
    assert {"received", "busy", "collision", "noise", "host_drop"} <= seen


@pytest.mark.parametrize("medium", ["array", "reference"])
def test_a_node_added_while_frames_are_on_the_air_hears_only_later_ones(medium):
    env = simpy.Environment()
    net = RadioNetwork(env, replace(RadioConfig(), shadowing_sigma_db=0.0), Streams(1).get, record=True,
                       medium=medium)
    net.add_node(0, (0.0, 0.0, 0.05))
    net.add_node(1, (0.5, 0.0, 0.05))
    heard = []
    net.on_receive = lambda node, payload, source, rssi, t: heard.append((node, payload))

    def script():
        net.send(0, b"first")
        while not net.medium.active:
            yield env.timeout(1e-4)
        net.add_node(2, (0.0, 0.5, 0.05))  # while the first frame is on the air
        yield env.timeout(0.1)
        net.send(0, b"second")
    env.process(script())
    env.run(0.3)
    assert (1, b"first") in heard and (2, b"first") not in heard and (2, b"second") in heard


def test_the_compiled_range_query_is_the_grid_query_bit_for_bit():
    """Random fields, antennas at several heights, some nodes on cells' edges and stacked on each other, senders
    everywhere (corners included): the compiled query returns the numpy grid query's rows and distances, to the bit."""
    from radio import range_query_compiled
    from radio.medium import distances_m
    from radio.neighbours import CellGrid
    rng = np.random.default_rng(11)
    checked = found = 0
    for n, side_m, cell_m in ((400, 120.0, 21.0), (3000, 300.0, 19.5), (50, 10.0, 25.0)):
        xy = rng.uniform(0, side_m, (n, 2))
        xy[:20] = np.round(xy[:20] / cell_m) * cell_m  # on cell edges
        xy[20:25] = xy[25]  # stacked
        where = np.column_stack([xy, rng.uniform(0.0, 1.5, n)])  # antennas at several heights
        ids = np.arange(n, dtype=np.int64) * 3 + 1  # ids are not rows
        grid = CellGrid(where[:, :2], cell_m)
        for row in [*range(0, n, max(1, n // 60)), 20, 25]:
            sx, sy, sz = where[row]
            cutoff = cell_m * rng.uniform(0.5, 1.0)
            rows = grid.candidates(sx, sy)
            d = distances_m(where[rows], sx, sy, sz)
            keep = (d <= cutoff) & (ids[rows] != ids[row])
            compiled_rows, compiled_d = range_query_compiled.rows_in_range(grid, where, ids, int(ids[row]),
                                                                           (sx, sy, sz), cutoff)
            assert compiled_rows.tolist() == rows[keep].tolist()
            assert compiled_d.tobytes() == d[keep].tobytes()
            checked += 1
            found += len(compiled_rows)
    assert checked > 150 and found > 1000



def test_the_cell_grid_orders_rows_by_cell_and_row_with_few_cells_and_with_many():
    """Under 65,536 cells the grid sorts 16-bit keys (numpy's radix sort), else the keys as they are: either
    way each cell's rows in row order, cells in key order."""
    from radio.neighbours import CellGrid
    rng = np.random.default_rng(5)
    for side_m, cell_m in ((100.0, 5.0), (3000.0, 5.0)):  # about 400 cells; about 360,000
        xy = rng.uniform(0, side_m, (5000, 2))
        xy[:50] = xy[50]  # rows sharing a cell
        grid = CellGrid(xy, cell_m)
        cells = np.floor(xy / cell_m).astype(np.int64) - grid.origin
        keys = cells[:, 0] * grid.rows_per_column + cells[:, 1]
        assert (int(keys.max()) < 2 ** 16) == (side_m < 1000)
        assert grid.order.tolist() == sorted(range(len(xy)), key=lambda row: (keys[row], row))
        assert grid.sorted_keys.tolist() == sorted(keys.tolist())
