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
timeout at every turn and do nothing else with SimPy. They are generators
that yield their delays, and ``Kernel.process_of_delays`` resumes them
with one event it puts back in the queue, where SimPy's machinery for a
process that may wait on anything made a wait cost twice as much: the same
entries in the same places (time, priority, event id).
"""

from __future__ import annotations

from collections.abc import Generator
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

    def process_of_delays(self, generator: Generator[float, None, None]) -> None:
        """Run ``generator`` as ``env.process`` runs a process that only ever waits on timeouts, where it yields
        the timeouts' delays (seconds) instead of the timeouts.

        The same entries in the queue (time, priority, event id) as the process: its start an urgent event now
        (SimPy's ``Initialize``), each wait a timeout made when the generator has yielded, its end an event now
        (the process's own, which nobody waits for). Without SimPy's machinery for a process, which may wait on
        any event (``Process._resume``): a wait costs 0.35 us instead of 0.72 (measured here), and a lamp run
        waits some 42,000 times. One
        event object is put back in the queue at every wait, as nothing else holds it. Unlike a process, an
        exception in the generator leaves ``run`` at once, not at the process event's turn: the run fails either
        way. (``self._eid`` is read at every use: the compiled MAC loop replaces SimPy's counter with one
        further along, ``radio.mac_compiled``.)"""
        def resume(event: Event) -> None:
            try:
                delay = next(generator)
            except StopIteration:
                event.callbacks = []
                heappush(self._queue, (self._now, NORMAL, next(self._eid), event))
                return
            if delay < 0:
                raise ValueError(f"Negative delay {delay}")
            event.callbacks = [resume]
            heappush(self._queue, (self._now + delay, NORMAL, next(self._eid), event))

        event = Event(self)
        event._ok, event._value = True, None
        event.callbacks = [resume]
        heappush(self._queue, (self._now, URGENT, next(self._eid), event))

    def advance_to(self, t_s: float) -> None:
        """Set the clock to ``t_s``; the caller checked that no event is due at or before it."""
        self._now = t_s
