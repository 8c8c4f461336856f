"""The world's kernel: SimPy's environment with its events made in fewer calls, the same events in the same order."""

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
