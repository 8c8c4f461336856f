"""The world's kernel: SimPy's environment with its events made in fewer calls, the same events in the same order."""

import itertools

import pytest
import simpy
from simpy.events import Timeout

from testbed.kernel import Kernel


def processes(env, log):
    """Processes that wait on timeouts of equal and unequal delays, values, a zero delay and a process event."""
    def ticker(name, delay, n):
        for k in range(n):
            value = yield env.timeout(delay, value=(name, k))
            log.append((env.now, name, value))

    def waiter():
        child = env.process(ticker("child", 0.25, 3))
        yield child
        yield env.timeout(0)
        log.append((env.now, "waiter", None))
    for name, delay in (("a", 0.1), ("b", 0.1), ("c", 0.3), ("d", 0.05)):
        env.process(ticker(name, delay, 12))
    env.process(waiter())


def test_the_kernels_timeouts_are_simpys_with_the_same_order_and_queue():
    reference, kernel = simpy.Environment(), Kernel()
    logs = ([], [])
    for env, log in zip((reference, kernel), logs, strict=True):
        processes(env, log)
        env.run(until=1.0)
    assert logs[0] == logs[1] and len(logs[0]) > 30
    assert [entry[:3] for entry in reference._queue] == [entry[:3] for entry in kernel._queue]  # time, priority, id
    made, own = kernel.timeout(0.5, "x"), Timeout(reference, 0.5, "x")
    assert type(made) is Timeout and vars(made).keys() == vars(own).keys()
    assert (made.env, made.callbacks, made.value, made._delay, made.ok) == (kernel, [], "x", 0.5, True)
    assert kernel.process is kernel.process and kernel.event is kernel.event  # bound once, not at every access
    with pytest.raises(ValueError, match="Negative delay"):
        kernel.timeout(-1.0)


def waiting(env, log, of_delays):
    """Processes of equal, unequal and zero delays, one that ends and one started by another, beside that plain
    process; each written once as a SimPy process of timeouts and once as a process of delays; and, half way,
    SimPy's id counter replaced by one further along (as the compiled MAC loop does)."""
    def delays(name, first_s, then_s):
        yield first_s
        for delay in then_s:
            log.append((env.now, name))
            yield delay
        log.append((env.now, name, "ends"))

    def start(name, first_s, then_s):
        if of_delays:
            env.process_of_delays(delays(name, first_s, then_s))
        else:
            def timeouts():
                for delay in delays(name, first_s, then_s):
                    yield env.timeout(delay)
            env.process(timeouts())

    def other():
        for k in range(8):
            yield env.timeout(0.1)
            log.append((env.now, "other"))
            if k == 1:  # started while events due now wait: a start is urgent, as SimPy's Initialize
                start("e", 0.1, [0.1] * 4)
            if k == 3:
                env._eid = itertools.count(next(env._eid) + 50)
    start("a", 0.0, [0.1] * 9)
    env.process(other())
    start("b", 0.1, [0.1, 0.0, 0.1, 0.2, 0.05, 0.05])
    start("c", 0.05, [0.1] * 3)  # ends at 0.35, before the others
    start("d", 0.1, [0.1] * 12)


def test_a_process_of_delays_takes_the_queue_places_of_the_process_of_timeouts():
    logs, queues = [], []
    for of_delays in (False, True):
        env, log = Kernel(), []
        waiting(env, log, of_delays)
        env.run(until=0.55)
        logs.append(log)
        queues.append([entry[:3] for entry in env._queue])  # time, priority, id
    assert logs[0] == logs[1] and len(logs[0]) > 20 and (0.35, "c", "ends") in logs[0]
    assert queues[0] == queues[1]
    env = Kernel()
    env.process_of_delays(iter([0.0, -1.0]))
    with pytest.raises(ValueError, match="Negative delay"):
        env.run(until=1.0)
