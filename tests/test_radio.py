"""The 802.15.4-like radio against closed forms and textbook MAC behaviour."""

import math
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest
import simpy

from radio import phy
from radio.config import RadioConfig
from radio.mac import BROADCAST
from radio.network import PayloadTooLarge, RadioNetwork
from testbed.rng import Streams

QUIET = RadioConfig(shadowing_sigma_db=0.0)
A, B, C = 1, 2, 3


def network(config=QUIET, seed=1, record=True):
    env = simpy.Environment()
    return env, RadioNetwork(env, config, Streams(seed).get, record=record)


def test_airtime_is_exact_to_the_microsecond():
    # 28-byte payload: (6 SHR+PHR + 9 MHR + 28 + 2 FCS) bytes x 32 us
    assert round(phy.airtime_s(phy.psdu_bytes(28)) * 1e6) == 1440
    assert round(phy.airtime_s(phy.MAX_PSDU_BYTES) * 1e6) == (6 + 127) * 32
    assert round(phy.airtime_s(phy.ACK_PSDU_BYTES) * 1e6) == 352


def test_ber_closed_form_at_derived_points():
    # g = 0: sum_{k=2}^{16} (-1)^k C(16,k) = (1-1)^16 - 1 + 16 = 15, so BER = 8/15 * 1/16 * 15 = 1/2
    assert phy.oqpsk_ber(0.0) == pytest.approx(0.5, rel=1e-12)
    # g large: the k = 2 term dominates: 8/15 * 1/16 * C(16,2) e^{-10 g} = 4 e^{-10 g}
    assert phy.oqpsk_ber(3.0) == pytest.approx(4 * math.exp(-30), rel=1e-6)
    # g = 1, summed here term by term with exact binomials
    exact = 8 / 15 / 16 * sum((-1) ** k * math.comb(16, k) * math.exp(20 * (1 / k - 1)) for k in range(2, 17))
    assert phy.oqpsk_ber(1.0) == pytest.approx(exact, rel=1e-9)


def test_ber_and_packet_success_are_monotonic_in_sinr():
    sinr_db = np.linspace(-10, 10, 400)
    ber = phy.oqpsk_ber(10 ** (sinr_db / 10))
    assert np.all(np.diff(ber) < 0) or np.all(np.diff(ber[ber > 0]) < 0)
    assert np.all(np.diff(phy.packet_success_prob(sinr_db, 40)) >= 0)
    assert np.all(np.diff(phy.cc2420_prr(sinr_db)) >= 0)


def test_noise_floor_and_datasheet_sensitivity():
    assert phy.thermal_noise_dbm() == pytest.approx(-106.99, abs=0.01)
    nf = phy.noise_figure_for_sensitivity_db()
    p_at_sensitivity = phy.packet_success_prob(-95.0 - phy.thermal_noise_dbm(nf), 20)
    assert p_at_sensitivity == pytest.approx(0.99, abs=1e-6)


def test_path_loss_and_pa_table():
    assert phy.path_loss_db(1.0) == pytest.approx(46.68)
    assert phy.path_loss_db(10.0, exponent=3.0) == pytest.approx(76.68)
    assert phy.pa_level_dbm(31) == 0.0 and phy.pa_level_dbm(3) == -25.0
    assert phy.pa_level_dbm(13) == pytest.approx(-8.5)


def rounds_of_simultaneous_sends(positions, rounds=300, mac="csma", payload=28):
    config = replace(QUIET, mac=mac)
    env, net = network(config)
    for node, pos in positions.items():
        net.add_node(node, pos)
    for k in range(rounds):
        for sender in (A, C):
            env.process(_send_at(env, net, sender, k * 0.05, payload))
    env.run()
    fates = Counter(fate for (_t, _f, _a, kind, src, _d, rx, _p, fate, *_r) in net.messages
                    if rx == B and kind == "data")
    return fates, net


def _send_at(env, net, sender, t, payload):
    yield env.timeout(t)
    net.send(sender, bytes(payload), BROADCAST)


def test_hidden_terminals_collide_at_a_receiver_between_them():
    # A and C 30 m apart: each hears the other at -91 dBm, under the -77 dBm CCA threshold.
    hidden = {A: (0.0, 0.0, 0.0), B: (20.0, 0.0, 0.0), C: (30.0, 0.0, 0.0)}
    fates, net = rounds_of_simultaneous_sends(hidden)
    assert fates["collision"] + fates["busy"] > 0.1 * 600
    # The carrier-sense case: A and C 2 m apart defer to each other.
    near = {A: (0.0, 0.0, 0.0), B: (1.0, 0.0, 0.0), C: (2.0, 0.0, 0.0)}
    cs_fates, cs_net = rounds_of_simultaneous_sends(near)
    assert cs_net.macs[A].deferrals + cs_net.macs[C].deferrals > 100
    assert net.macs[A].deferrals + net.macs[C].deferrals == 0
    assert cs_fates["received"] > 0.9 * 600
    assert (cs_fates["collision"] + cs_fates["busy"]) * 3 < fates["collision"] + fates["busy"]


def test_tinyos2_backoff_defers_too():
    near = {A: (0.0, 0.0, 0.0), B: (1.0, 0.0, 0.0), C: (2.0, 0.0, 0.0)}
    fates, net = rounds_of_simultaneous_sends(near, mac="tinyos2")
    assert net.macs[A].deferrals + net.macs[C].deferrals > 20
    assert fates["received"] > 0.9 * 600


def storm(seed=3, nodes=10, frames=40, config=None):
    config = config or RadioConfig(shadowing_sigma_db=4.0, tx_host_drop_prob=0.05, rx_host_drop_prob=0.05,
                                   queue_limit=4, mac="csma")
    env, net = network(config, seed=seed)
    rng = np.random.default_rng(seed)
    for n in range(nodes):
        net.add_node(n, (float(rng.uniform(0, 3)), float(rng.uniform(0, 3)), 0.05))
    for n in range(nodes):
        for k in range(frames):
            env.process(_send_at(env, net, n, k * 0.002, bytes(20)))
    env.run(until=60.0)
    return net


def test_broadcast_storm_finishes_and_accounts_for_every_frame():
    net = storm()
    assert all(not mac.queue for mac in net.macs.values())
    sent = sum(c.sent for c in net.counters.values())
    assert sent == 400
    by_frame: dict[int, list] = {}
    for row in net.messages:
        by_frame.setdefault(row[1], []).append(row)
    assert set(by_frame) == set(range(sent))
    for rows in by_frame.values():
        sender_fates = [r for r in rows if r[6] == ""]
        receiver_fates = [r for r in rows if r[6] != ""]
        if sender_fates:  # never on the air: host drop, full queue, or channel-access failure
            assert len(sender_fates) == 1 and not receiver_fates
            assert sender_fates[0][8] in ("host_drop", "channel_access_failure")
        else:  # on the air: exactly one fate at each of the other nodes within the cutoff
            receivers = [r[6] for r in receiver_fates]
            assert len(receivers) == len(set(receivers)) and rows[0][4] not in receivers
            assert {r[8] for r in receiver_fates} <= {"received", "noise", "collision", "busy", "host_drop"}
    fates = Counter(r[8] for r in net.messages)
    assert fates["received"] > 0 and fates["collision"] + fates["busy"] > 0
    assert fates["host_drop"] > 0 and fates["channel_access_failure"] > 0
    assert sum(c.received for c in net.counters.values()) == fates["received"]


def test_radio_is_deterministic_per_seed():
    assert storm(seed=5).messages == storm(seed=5).messages
    assert storm(seed=5).messages != storm(seed=6).messages


def test_unicast_is_acknowledged_and_retried():
    env, net = network(replace(QUIET, mac="csma"))
    net.add_node(1, (0.0, 0.0, 0.0))
    net.add_node(2, (5.0, 0.0, 0.0))
    got = []
    net.on_receive = lambda node, payload, source, rssi, t: got.append((node, payload, source))
    net.send(1, bytes(10), 2)
    env.run()
    acks = [r for r in net.messages if r[3] == "ack"]
    assert got == [(2, bytes(10), 1)] and len(acks) == 1 and acks[0][8] == "received" and acks[0][6] == 1
    # unicast to a node out of reach: 1 + 3 retries, then no_ack
    env, net = network(replace(QUIET, mac="csma"))
    net.add_node(1, (0.0, 0.0, 0.0))
    net.add_node(2, (2000.0, 0.0, 0.0))
    net.send(1, b"x", 2)
    env.run()
    assert net.macs[1].transmitted == 4
    assert [r[8] for r in net.messages] == ["no_ack"]


def test_oversize_payload_is_a_clear_error():
    _env, net = network()
    net.add_node(1, (0.0, 0.0, 0.0))
    with pytest.raises(PayloadTooLarge, match=r"29 bytes.*limit of 28"):
        net.send(1, bytes(29))


def test_half_duplex_receiver_misses_frames_while_sending():
    env, net = network(replace(QUIET, mac="csma", cca_threshold_dbm=0.0))  # CCA never busy: they overlap
    net.add_node(1, (0.0, 0.0, 0.0))
    net.add_node(2, (1.0, 0.0, 0.0))
    for node in (1, 2):
        net.send(node, bytes(28))
    env.run()
    fates = sorted(r[8] for r in net.messages)
    assert "busy" in fates


def test_shadowing_is_static_per_link_and_symmetric():
    _env, net = network(RadioConfig(shadowing_sigma_db=4.0))
    values = [net.shadowing.link_db(a, b) for a in range(20) for b in range(20) if a < b]
    assert values == [net.shadowing.link_db(b, a) for a in range(20) for b in range(20) if a < b]
    assert np.std(values) == pytest.approx(4.0, rel=0.15)


@pytest.mark.parametrize("compiled", [True, False])
def test_batched_link_draws_equal_seed_sequence_draws(monkeypatch, compiled):
    from radio import links_compiled
    from radio.links import KeyedStates, keyed_normal

    monkeypatch.setattr(links_compiled, "enabled", compiled)
    for seed in (0, 7, 2**40 + 3, 2**63 - 1):
        a, b = np.array([0, 1, 9999, 65535, 3]), np.array([3, 4, 10000, 1, 2**32 + 5])
        states = KeyedStates(seed).states(1, a, b)
        expected = [np.random.SeedSequence(seed, spawn_key=(1, int(x) & 0xFFFFFFFF, int(y) & 0xFFFFFFFF))
                    .generate_state(2).tolist() for x, y in zip(a, b, strict=True)]
        assert np.column_stack(states).tolist() == expected  # the hash: bit for bit
        np.testing.assert_allclose(KeyedStates(seed).normals(1, a, b),  # log and cos: numpy's, not math's
                                   [keyed_normal(seed, 1, int(x), int(y)) for x, y in zip(a, b, strict=True)],
                                   rtol=1e-14, atol=0)


def test_compiled_link_states_are_numpys_bit_for_bit(monkeypatch):
    """SeedSequence's mixing link by link (``links_compiled``) against the whole-array uint32 arithmetic, on
    100,000 keys per seed (ids up to 2^32 + a few, whose low 32 bits count)."""
    from radio import links_compiled
    from radio.links import KeyedStates

    rng = np.random.default_rng(11)
    for seed in (0, 3, 2**33 + 1, 2**64 - 1, 2**80 + 9):
        keyed = KeyedStates(seed)
        a, b = rng.integers(0, 2**32 + 10, 100_000), rng.integers(0, 70_000, 100_000)
        for tag in (1, 2):
            compiled = keyed.states(tag, a, b)
            monkeypatch.setattr(links_compiled, "enabled", False)
            reference = keyed.states(tag, a, b)
            monkeypatch.setattr(links_compiled, "enabled", True)
            assert all(x.dtype == y.dtype and x.tobytes() == y.tobytes()
                       for x, y in zip(compiled, reference, strict=True))


def test_range_query_with_a_position_table_equals_position_callables():
    """The world's position table is a faster way to the same receivers, powers and fates."""
    positions = np.random.default_rng(3).uniform(0, 40, (60, 3))
    positions[:, 2] = 0.05
    results = []
    for table in (False, True):
        env = simpy.Environment()
        net = RadioNetwork(env, RadioConfig(tx_power_dbm=-25.0), Streams(5).get, record=True)
        for i, p in enumerate(positions):
            net.add_node(i, tuple(p), in_table=table)
        if table:
            net.use_position_table(lambda: positions)
        for i in range(0, 60, 3):
            env.process(_beacon_at(env, net, i, 0.01 * i))
        env.run(2.0)
        results.append(net.messages)
    assert results[0] == results[1] and len(results[0]) > 100
    medium = net.medium
    receivers, d = medium.in_range(0)
    assert 0 < len(receivers) < 59 and (d <= medium.cutoff_range_m(0)).all()
    # beyond the range nobody hears the frame: no fate at all is recorded for those nodes
    far = {i for i in range(1, 60) if np.linalg.norm(positions[i] - positions[0]) > medium.cutoff_range_m(0)}
    assert far and not far & {m[6] for m in results[1] if m[4] == 0}


def _beacon_at(env, net, node, t_s):
    yield env.timeout(t_s)
    net.send(node, b"beacon-%d" % node)


def test_scalar_ber_equals_the_vectorized_annex_e_sum():
    g = np.concatenate([np.linspace(0, 80, 20001), [1e-9, 0.5, 1.0, 3.0]])
    scalar = np.array([phy.oqpsk_ber_scalar(float(x)) for x in g])
    np.testing.assert_allclose(scalar, phy.oqpsk_ber(g), rtol=1e-9, atol=1e-12)


def test_ber_skips_only_terms_that_are_exactly_zero():
    # the whole sum at every g, as before the shortcut, against the shortcut on mixed and on split arrays
    rng = np.random.default_rng(5)
    g = np.concatenate([rng.uniform(0, 120, 5000), 10 ** rng.uniform(-3, 5, 5000), [phy.BER_ZERO_SINR, 0.0]])
    whole = phy._annex_e_ber(g)
    assert np.all(whole[g >= phy.BER_ZERO_SINR] == 0.0) and np.any(whole[g < phy.BER_ZERO_SINR] > 0)
    assert phy.oqpsk_ber(g).tobytes() == whole.tobytes()
    weak = g[g < 20]
    assert phy.oqpsk_ber(weak).tobytes() == phy._annex_e_ber(weak).tobytes()
    assert phy.oqpsk_ber(g[:7]).tobytes() == whole[:7].tobytes()
    assert phy.oqpsk_ber(1e6) == 0.0 and phy.oqpsk_ber(0.0) == 0.5


def test_kept_link_shadowing_equals_links_drawn_each_time(monkeypatch):
    from radio import medium

    kept = traffic_messages(4.0)
    monkeypatch.setattr(medium, "LINK_ROWS_MAX", 0)
    assert traffic_messages(4.0) == kept and len(kept) > 100


def traffic_messages(sigma_db):
    env = simpy.Environment()
    net = RadioNetwork(env, RadioConfig(tx_power_dbm=-25.0, shadowing_sigma_db=sigma_db), Streams(2).get,
                       record=True)
    positions = np.random.default_rng(4).uniform(0, 20, (30, 2))
    for i, (x, y) in enumerate(positions):
        net.add_node(i, (x, y, 0.05))
    for i in range(30):
        env.process(_beacon_at(env, net, i, 0.013 * i))
    env.run(1.0)
    return net.messages
