"""The world's discrete-event kernel: SimPy's environment, and a clock a process may move on by itself.

A physics step is one SimPy event every 10 ms. Where a population is all
there is, nothing else happens between two steps for most of a control
period, and the kernel's work per event (a timeout made, pushed on the
heap, popped, the process resumed) costs as much as a small world's step.
``World._physics`` then takes its next steps back to back: while the next
event due (``peek``) lies after the next step's time, no other event could
come first or see the world between them, so the step is taken at once with
the clock set to its time (``advance_to``), as SimPy would set it. The times
are the same floats (each the last plus the step, as a timeout computes
them); an event due at the same time as a step stops the run of steps,
because it was scheduled first and SimPy would run it first. For the
explicit drive the step the event brings and the run after it are one
compiled call where pymunk's step wrapper would do nothing more
(``World._steps_in_one_call``, ``chipmunk_compiled.steps``).

The world's own processes (physics, control ticks, ``every``) wait on a
timeout at every turn and do nothing else with SimPy. ``Kernel.repeat``
runs such a loop as a callback that puts its event back in the queue,
where SimPy's process machinery resumed a generator (``Process._resume``):
the same entries in the same places (time, priority, event id), about
1 us less per event, and a lamp run has some 40,000.
"""

from __future__ import annotations

from collections.abc import Callable
from heapq import heappush
from typing import Any

import simpy
from simpy.core import BoundClass
from simpy.events import NORMAL, URGENT, Event, Timeout


class Kernel(simpy.Environment):
    def __init__(self, initial_time: float = 0) -> None:
        super().__init__(initial_time)
        # SimPy binds its event classes (``env.timeout``, ``env.process``, ...) to the environment once, but only
        # those in the instance's own class: in a subclass, every ``env.timeout`` made a new bound method.
        for name, value in vars(simpy.Environment).items():
            if type(value) is BoundClass:
                setattr(self, name, getattr(self, name))
        self.timeout = self._timeout

    def _timeout(self, delay: float, value: Any = None) -> Timeout:
        """``Timeout(env, delay, value)``, SimPy's own event with the same fields and the same place in the queue
        (time, priority, event id), made in one call instead of three: the world's processes make one at every
        control tick and physics step."""
        if delay < 0:
            raise ValueError(f"Negative delay {delay}")
        event = Timeout.__new__(Timeout)
        event.env, event.callbacks, event._value, event._delay, event._ok = self, [], value, delay, True
        heappush(self._queue, (self._now + delay, NORMAL, next(self._eid), event))
        return event

    def repeat(self, call: Callable[[], float | None], delay_s: float) -> None:
        """Call ``call()`` after ``delay_s``, then again after each delay it returns, until it returns None.

        What ``env.process(loop())`` does for ``def loop(): yield env.timeout(delay_s); while (d := call()) is
        not None: yield env.timeout(d)``, with the same entries in the queue: its start an urgent event now
        (SimPy's ``Initialize``), each wait a timeout made when ``call`` has returned, its end an event now (the
        process's own, which nobody waits for). One event object is put back each time, as nothing else
        holds it. Unlike a process, an exception in ``call`` leaves ``run`` at once, not at the process
        event's turn: the run fails either way. (``self._eid`` is read at every use: the compiled MAC loop
        replaces SimPy's counter with one further along, ``radio.mac_compiled``.)"""

        def wait(event: Event, delay: float | None) -> None:
            if delay is None:
                event.callbacks = []
                heappush(self._queue, (self._now, NORMAL, next(self._eid), event))
                return
            if delay < 0:
                raise ValueError(f"Negative delay {delay}")
            event.callbacks = [fire]
            heappush(self._queue, (self._now + delay, NORMAL, next(self._eid), event))

        def fire(event: Event) -> None:
            wait(event, call())

        event = Event(self)
        event._ok, event._value = True, None
        event.callbacks = [lambda started: wait(started, delay_s)]
        heappush(self._queue, (self._now, URGENT, next(self._eid), event))

    def advance_to(self, t_s: float) -> None:
        """Set the clock to ``t_s``; the caller checked that no event is due at or before it."""
        self._now = t_s
