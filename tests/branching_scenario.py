"""The lamp, except that a run with second = "triangle" fails as its result is made: for testing that a forked
branch's failure leaves its run to be run alone (runs.branching)."""

from runs.scenarios.lamp import LampScenario


class FailingLamp(LampScenario):
    name = "failing_lamp"

    def _result(self, run, *args, **kwargs):
        if run.params.second == "triangle":
            raise RuntimeError("second = triangle always fails")
        return super()._result(run, *args, **kwargs)


FAILING_LAMP = FailingLamp()
