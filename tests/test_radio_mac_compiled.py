"""The compiled MAC loop (``RadioNetwork(..., mac_loop="compiled")``) against the SimPy processes it stands for.

Each case runs the same traffic twice, once with a process per node and once with the loop, and compares
every copy handed to a host (node, payload, source, RSSI, time, in order), the network's and every node's
fates, and the final state of every backoff stream and of the medium's error stream: the loop must make the
same draws in the same order, not only the same statistics.
"""

import math

import numpy as np
import pytest
import simpy

from agents.random_walk import RandomWalkPopulation
from radio import mac_compiled
from radio.config import RadioConfig
from radio.network import RadioNetwork
from testbed.arena import Arena
from testbed.placement import random_poses
from testbed.platforms import EPUCK
from testbed.rng import Streams
from testbed.world import World


def traffic(mac_loop, n=40, side_m=3.0, rate_hz=20.0, duration_s=1.0, seed=3, grid_min_nodes=None,
            moving=False, together=False, late_node=False, many=False, twice=False, **settings):
    """``n`` nodes on a square, each sending broadcasts of 1-27 bytes (Poisson, ``rate_hz`` each; or, with
    ``together``, every node at once every 50 ms, so that backoffs tie to the bit, and with ``twice`` two
    frames each, by ``send_many`` with ``many``); with ``moving``, the
    position table changes every 10 ms as a world's does; halfway, node 5 is switched off and, with
    ``late_node``, one more node joins (while frames are on the air). Returns what the comparison reads."""
    env = simpy.Environment()
    streams = Streams(seed)
    network = RadioNetwork(env, RadioConfig(**settings), streams.get, mac_loop=mac_loop)
    rng = np.random.default_rng(seed)
    table = [np.column_stack([rng.uniform(0, side_m, (n, 2)), np.full(n, 0.05)])]
    for node in range(n):
        network.add_node(node, lambda node=node: tuple(table[0][node]), in_table=True)
    network.use_position_table(lambda: table[0])
    if grid_min_nodes is not None:
        network.medium.grid_min_nodes = grid_min_nodes
    copies = []
    network.on_receive = lambda node, payload, source, rssi, t: copies.append((node, payload, source, rssi, t))

    def receive_many(nodes, payload, source, rssi, t):
        copies.extend((node, payload, source, float(r), t)
                      for node, r in zip(nodes.tolist(), rssi.tolist(), strict=True))
    network.bulk_receiver = (network.on_receive, receive_many)
    draws = np.random.default_rng(seed + 1)

    def senders():
        k = 0
        while True:
            if together:
                yield env.timeout(0.05)
                sources = [*range(n), *range(n)] if twice else list(range(n))  # (twice: a second, into a queue)
                payloads = [bytes([k % 256]) * (1 + node % 27) for node in sources]
                if many:  # (``send_many``: the loop's queues filled in one call)
                    network.send_many(sources, payloads, [0xFFFF] * len(sources))
                else:
                    for node, payload in zip(sources, payloads, strict=True):
                        network.send(node, payload)
            else:
                yield env.timeout(float(draws.exponential(1.0 / (rate_hz * n))))
                network.send(int(draws.integers(0, n)), bytes([k % 256]) * int(draws.integers(1, 28)))
            k += 1

    def mover():
        while True:
            yield env.timeout(0.01)
            table[0] = table[0] + draws.normal(0, 0.01, table[0].shape) * [1, 1, 0]
    env.process(senders())
    if moving:
        env.process(mover())
    env.run(duration_s / 2)
    if n > 5:
        network.set_enabled(5, False)  # its queue flushed, and its copies dropped at the host
    if late_node:
        table[0] = np.concatenate([table[0], [[side_m / 2, side_m / 2, 0.05]]])
        network.add_node(n, lambda: tuple(table[0][n]), in_table=True)
        n += 1
    env.run(duration_s)
    return {"copies": copies, "fates": dict(network.fates),
            "nodes": [dict(network.counters[node].fates) for node in range(n)],
            "backoff": [streams.get(f"radio/backoff/{node}").bit_generator.state for node in range(n)],
            "errors": network.medium.errors.bit_generator.state,
            "loop": network.loop is not None}


CASES = {
    "tinyos2": ({}, ("received", "busy", "collision", "host_drop")),
    "csma, access failures": ({"mac": "csma", "max_csma_backoffs": 1, "rate_hz": 60}, ("channel_access_failure",)),
    "tinyos2 bounded": ({"max_congestion_backoffs": 2, "rate_hz": 60}, ("channel_access_failure",)),
    "capture, full queues": ({"capture": True, "queue_limit": 1, "rate_hz": 80}, ("collision", "host_drop")),
    "host drops": ({"rx_host_drop_prob": 0.3, "tx_host_drop_prob": 0.2}, ("host_drop",)),
    "no shadowing": ({"shadowing_sigma_db": 0.0}, ("received",)),
    "ties": ({"together": True}, ("received", "collision")),
    "a node joins": ({"late_node": True, "rate_hz": 40}, ("received", "collision")),
    "csma ties": ({"together": True, "mac": "csma", "min_be": 1}, ("received",)),
    "send_many, full queues, host drops": ({"together": True, "many": True, "twice": True, "queue_limit": 1,
                                            "tx_host_drop_prob": 0.2}, ("received", "host_drop")),
    "field, grid": ({"n": 300, "side_m": 50.0, "grid_min_nodes": 50, "moving": True, "tx_power_dbm": -25,
                     "rate_hz": 5}, ("received", "noise")),
}


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_the_compiled_mac_loop_gives_the_processes_copies_fates_and_draws(case):
    settings, fates = CASES[case]
    processes, loop = traffic("processes", **settings), traffic("compiled", **settings)
    assert loop["loop"] and not processes["loop"]
    assert len(loop["copies"]) > 100
    for key in ("copies", "fates", "nodes", "backoff", "errors"):
        assert loop[key] == processes[key], key
    for fate in fates:  # the case reaches what it is meant to test
        assert loop["fates"].get(("data", fate), 0) > 0, fate


def test_the_loop_keeps_links_near_each_sender_on_a_large_network_and_draws_them_again_as_it_moves(monkeypatch):
    """Beyond ``LINK_ROWS_MAX`` nodes each sender keeps its links within its range plus a margin; robots that
    move beyond it make the loop draw again (here the margin is made small, so that they do)."""
    for module in ("radio.medium", "radio.mac_compiled"):
        monkeypatch.setattr(f"{module}.LINK_ROWS_MAX", 100)
        monkeypatch.setattr(f"{module}.LINK_MARGIN_M", 0.05)
    settings = {"n": 300, "side_m": 50.0, "grid_min_nodes": 50, "moving": True, "tx_power_dbm": -25,
                "rate_hz": 5, "duration_s": 2.0}
    processes, loop = traffic("processes", **settings), traffic("compiled", **settings)
    for key in ("copies", "fates", "nodes", "backoff", "errors"):
        assert loop[key] == processes[key], key


def field_world(mac_loop, n=150, seed=2):
    """The scale scenario's robots on a small field (bench/scale.py's power and density), random walking and
    beaconing at 1 Hz, their copies logged as the agent gets them (each tick's ``RxBatch``: the processes hand
    them over frame by frame, the loop a run's in one call)."""
    area_m = math.sqrt(n / 0.0538)
    world = World(Arena(area_m=(area_m, area_m)), seed)
    network = RadioNetwork(world.env, RadioConfig(tx_power_dbm=-25.0), world.streams.get, mac_loop=mac_loop)
    world.attach_radio(network)
    poses = random_poses(n, (0.0, 0.0, area_m, area_m), EPUCK.radius_m, world.streams.get("placement"))
    robots = [world.add_robot(EPUCK, pose) for pose in poses]
    population = world.add_population("epuck", robots, RandomWalkPopulation(), {"beacon_period_s": 1.0})
    received = []
    collect = population.collect_rx

    def collect_rx():
        batch = collect()
        if batch is not None:
            received.append((batch.robots, batch.robot.tolist(), batch.source.tolist(), batch.rssi_dbm.tolist(),
                             batch.t_s.tolist(), batch.payload.tolist(), batch.payloads))
        return batch
    population.collect_rx = collect_rx
    return world, network, received


def test_a_world_on_the_compiled_loop_runs_as_on_the_processes():
    """The loop between a world's physics steps and control ticks: the same copies at the same times, the
    same fates, the same poses (the loop never runs past the next SimPy event)."""
    runs = []
    for mac_loop in ("processes", "compiled"):
        world, network, received = field_world(mac_loop)
        world.run(3.0)
        runs.append((received, dict(network.fates), world.bodies.poses().tobytes(), network.loop is not None))
    (received_p, fates_p, poses_p, loop_p), (received_c, fates_c, poses_c, loop_c) = runs
    assert loop_c and not loop_p
    assert len(received_c) > 40 and fates_c[("data", "received")] > 1000
    assert received_c == received_p
    assert fates_c == fates_p
    assert poses_c == poses_p


def test_the_compiled_loop_refuses_a_unicast_and_stays_out_where_it_does_not_apply():
    env = simpy.Environment()
    streams = Streams(1)
    network = RadioNetwork(env, RadioConfig(), streams.get, mac_loop="compiled")
    network.add_node(0, (0.0, 0.0, 0.05))
    network.add_node(1, (1.0, 0.0, 0.05))
    with pytest.raises(ValueError, match="mac_loop = 'compiled' sends broadcasts only"):
        network.send(0, b"x", destination=1)
    with pytest.raises(ValueError, match="mac_loop must be one of processes, compiled"):
        RadioNetwork(env, RadioConfig(), streams.get, mac_loop="fast")
    for settings, record in (({"fading_sigma_db": 1.0}, False), ({"board_sigma_db": 1.0}, False), ({}, True)):
        other = RadioNetwork(env, RadioConfig(**settings), streams.get, record=record, mac_loop="compiled")
        assert other.loop is None and not mac_compiled.applies(other)


def a_frame_against_a_move(mac_loop, zero_delays):
    """Node 0 sends at 1 s with no backoff (CSMA-CA at BE 0), so its frame starts exactly at 1 s + CCA +
    turnaround; a SimPy process moves node 1 out of range at that very time, after ``zero_delays`` zero-time
    steps. Whether node 1 hears the frame is decided by SimPy's order of equal times alone."""
    from radio import phy

    env = simpy.Environment()
    network = RadioNetwork(env, RadioConfig(mac="csma", min_be=0, max_be=0, shadowing_sigma_db=0.0), Streams(1).get,
                           mac_loop=mac_loop)
    where = {0: (0.0, 0.0, 0.05), 1: (1.0, 0.0, 0.05)}
    for node in (0, 1):
        network.add_node(node, lambda node=node: where[node])
    heard = []
    network.on_receive = lambda node, payload, source, rssi, t: heard.append((node, t))

    def sender():
        yield env.timeout(1.0)
        network.send(0, b"x")

    def mover():
        yield env.timeout(1.0)
        for _ in range(zero_delays):
            yield env.timeout(0)
        yield env.timeout(phy.CCA_S)
        yield env.timeout(phy.TURNAROUND_S)
        where[1] = (1000.0, 0.0, 0.05)
    env.process(sender())
    env.process(mover())
    env.run(2.0)
    return heard


def test_the_loop_takes_its_place_among_simpys_events_at_equal_times():
    outcomes = []
    for zero_delays in range(4):
        heard = a_frame_against_a_move("processes", zero_delays)
        assert a_frame_against_a_move("compiled", zero_delays) == heard, zero_delays
        outcomes.append(bool(heard))
    assert set(outcomes) == {False, True}  # the move falls before the frame's start, and after it
