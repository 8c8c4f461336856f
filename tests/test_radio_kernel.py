"""The radio wired into the kernel: Action.tx goes on the air, frames arrive in Observation.rx."""

import math

from agents.api import Action, AgentInfo, Observation, TxFrame
from agents.beacon import BEACON
from radio.config import RadioConfig
from radio.network import RadioNetwork
from runs.scenarios.avoid import AVOID, AvoidParams
from runs.spec import RecordSpec, RunSpec
from testbed.arena import Arena
from testbed.platforms import EPUCK
from testbed.world import World


class Talker:
    """Sends one frame at tick 0; records what it receives."""

    def __init__(self, payload: bytes | None) -> None:
        self.payload, self.rx = payload, []

    def reset(self, info: AgentInfo) -> None:
        self.info = info

    def step(self, obs: Observation) -> Action:
        self.rx.extend(obs.rx)
        if obs.tick == 0 and self.payload:
            return Action(tx=(TxFrame(self.payload),))
        return Action()


def test_a_frame_sent_by_one_agent_reaches_the_others():
    world = World(Arena(), seed=2, sensor_noise=False)
    world.attach_radio(RadioNetwork(world.env, RadioConfig(shadowing_sigma_db=0.0), world.streams.get))
    agents = [Talker(b"hello" if k == 0 else None) for k in range(3)]
    for k, agent in enumerate(agents):
        robot = world.add_robot(EPUCK, (0.2 + 0.3 * k, 0.45, 0.0))
        world.add_agent(robot, agent, phase_s=0.0)
    world.run(1.0)
    assert agents[0].rx == []
    for agent in agents[1:]:
        assert [(f.payload, f.source) for f in agent.rx] == [(b"hello", 0)]
        frame = agent.rx[0]
        assert -80 < frame.rssi_dbm < -30 and 0 < frame.t_s < 0.02


def test_an_oversize_frame_from_an_agent_is_an_error():
    world = World(Arena(), seed=2)
    world.attach_radio(RadioNetwork(world.env, RadioConfig(), world.streams.get))
    world.add_agent(world.add_robot(EPUCK, (0.5, 0.45, 0.0)), Talker(bytes(40)), phase_s=0.0)
    try:
        world.run(1.0)
    except ValueError as e:
        assert "40 bytes" in str(e) and "payload_limit_bytes" in str(e)
    else:
        raise AssertionError("oversize payload was accepted")


def test_beacon_run_exchanges_frames_on_the_table():
    params = AvoidParams(robots=10, controller="beacon", radio=RadioConfig())
    run = RunSpec("0000", 0, "avoid", 0, 5, 30.0, params, RecordSpec(trajectories=False, messages=True))
    result = AVOID.run(run)
    m = result.metrics
    # 10 robots beaconing at 1 Hz for 30 s
    assert 280 <= m["frames_sent"] <= 310
    # on a 1.5 x 0.9 m table at 0 dBm every robot hears nearly every beacon
    assert m["frames_received"] > 0.95 * 9 * m["frames_sent"]
    fates = {row[8] for row in result.messages}
    assert "received" in fates
    assert BEACON.size <= 28 and not math.isnan(m["mean_distance_m"])


def test_a_scenario_wrapping_on_receive_sees_every_delivery():
    """Bulk delivery goes through whatever ``on_receive`` is at the time (scenarios count packets there)."""
    world = World(Arena(), seed=2, sensor_noise=False)
    network = RadioNetwork(world.env, RadioConfig(), world.streams.get)
    world.attach_radio(network)
    agents = [Talker(b"hi %d" % k) for k in range(8)]
    for k, agent in enumerate(agents):
        world.add_agent(world.add_robot(EPUCK, (0.2 + 0.15 * k, 0.45, 0.0)), agent, phase_s=0.0)
    seen, deliver = [], network.on_receive

    def counting(node, payload, source, rssi_dbm, t_s):
        seen.append(node)
        deliver(node, payload, source, rssi_dbm, t_s)
    network.on_receive = counting
    world.run(1.0)
    assert len(seen) == sum(c.received for c in network.counters.values()) == sum(len(a.rx) for a in agents) > 20
