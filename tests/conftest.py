import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def pytest_configure(config) -> None:
    """Compile numba's kernels into their cache once, before pytest-xdist's workers start (in the controller, or
    the one process without xdist). On a fresh clone each worker compiled them inside its first test that
    needed them, a minute or more on a loaded machine: inside a live emulator's start, longer than an agent's
    30 s wait for it."""
    if hasattr(config, "workerinput"):  # a worker: the controller compiled them
        return
    from runs.kernels import warm_all
    warm_all()
