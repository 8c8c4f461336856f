"""The lamp run's speed, and what the whole 800-run protocol costs on this machine.

1. One lamp run (seed 002, direct, triangle -> circle, radio on; each figure
   the median of ``--repeat`` runs of it, 3 by default: on a shared machine one
   run's wall time can be off by a quarter) on the
   lamp's default radio (the e-puck board profile) with the analytic
   tracker and with the image tracker (every frame rendered and segmented,
   640 x 480 at 10 Hz), and on the generic radio, same seed: simulated
   seconds per wall second of each, and their ratios. For the analytic run,
   the wall time by layer (physics: drive and pymunk steps at 100 Hz;
   control: the ten robots' sensing, agent and actuation at 15.6 Hz; the
   rest: tracker, radio, monitors and SimPy), and the rtf each layer alone
   would allow; and within them the agents' own ``step`` and pymunk's
   ``Space.step``, the part no speed-up of the testbed's own code removes.
   A lossy radio makes runs longer in simulated time (robots wait for
   fixes), not slower per simulated second. The runs start after
   numba's compiled kernels are loaded (once per process, printed); one
   more run with the compiled IR queries, IR readings and floor readings off
   (``testbed.segment_query_compiled.enabled``, ``testbed.proximity_compiled.enabled``,
   ``testbed.floor_compiled.enabled``) gives their ratio, and one with only
   their fusion into one call per tick off (``testbed.sensing_compiled.enabled``:
   each sensor's compiled loop called on its own) gives that one's, and one
   with the joint drive's steps one by one through pymunk's ``Space.step``
   (``testbed.world.STEPS_IN_ONE_CALL`` off) gives the ratio of its steps in
   one call (``chipmunk_compiled.joint_steps``) and pymunk's step time.
2. The protocol of runs/experiments/lamp.toml (800 runs) through the batch
   runner with ``--jobs`` processes: ``--subset`` runs spread over the whole
   grid (``subset / 8`` replicates of each combination and scheme), then
   twice as many: 800 runs extrapolated as the fixed cost the two imply
   (the worker pool's start, the kernels' loading, the tail) plus the cost
   per run the extra runs took (stated as extrapolated; the linear
   extrapolation from the first subset, which charges the fixed cost
   800 / subset times, printed beside), or with ``--full`` all 800,
   measured. A subset's runs need not last as long in simulated time as
   the protocol's (a run ends when its configurations form or time out);
   the simulated seconds per run are printed so the two can be compared.
   On 2026-12-17 the 800 runs measured 1,409 s where 8 and 16 runs had
   extrapolated to about 900; on 2026-12-22, 8 and 16 runs extrapolated to
   1,003 s for one tree and 645 s for its parent, whose whole protocols
   measured 914 s and 1,011 s: for a before/after ratio, use ``--full``.
   Measured twice, side by side: as ``testbed run`` runs it, the runs of a
   replicate and scheme sharing their starts (``runs.branching``: one
   random phase for four runs, one phase 1 for two), and then every run
   from its own start (``--no-shared-starts``), the same results.

3. With ``--before REV``: the same protocol subset (with ``--full``, all
   800 runs) on a worktree of REV (an earlier commit: the code before an
   optimization), just after this tree's,
   and ``--rounds`` rounds of the one-run rates, this tree's and then REV's,
   alternating, each in a fresh process: the ratio of each round, and their
   median. (On this shared VM the speed drifted by half within one
   invocation, so a "before" measured ten minutes after the "after" told
   more about the machine than the code.) A fresh worktree has no numba
   cache: its kernels are compiled before its protocol (else its workers
   compiled them inside the timed runs, 26 s of them), and each process of
   the rounds makes one untimed run first.
   With ``--before-python PY`` the "before" side runs under another
   interpreter (another venv's python with this project installed), on
   REV's worktree or, without ``--before``, on this tree: how much an
   interpreter's build alone changes (the Makefile's choice of one).
   Run it with ``taskset -c 0`` for the one-core rtf (the protocol then runs
   its jobs on one core too; leave taskset off for the 2-core wall time).

Usage: python bench/lamp.py [--subset 16] [--jobs 2] [--full] [--before REV] [--before-python PY] [--rounds 3]
       [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Scripts here are named like the packages they measure; keep this folder off the import path
# (spawned worker processes inherit the path).
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

from runs.runner import run_experiment  # noqa: E402
from runs.scenarios.lamp import LAMP, LampParams  # noqa: E402
from runs.spec import RecordSpec, RunSpec, load_experiment, run_seed  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def one_run(tracker: str, profile: str = "epuck_board") -> tuple[float, float, str, dict[str, float]]:
    """(simulated s, wall s, status, wall s by layer; within them, ``agents`` and ``pymunk`` where the tree
    measures them)."""
    params = LampParams(first="triangle", second="circle", tracker=tracker, radio_profile=profile)
    run = RunSpec("0000", 0, "lamp", 0, run_seed(2002, 0), 640.0, params, RecordSpec(trajectories=False))
    start = time.perf_counter()
    result = LAMP.run(run)
    wall = time.perf_counter() - start
    return result.sim_time_s, wall, result.status, {**result.extra["wall_s"], **result.extra.get("within_s", {})}


def median_run(repeat: int, tracker: str = "analytic",
               profile: str = "epuck_board") -> tuple[float, float, str, dict[str, float]]:
    """``one_run`` ``repeat`` times (the same run, the same result): the one with the median wall time, so
    that one noisy minute on a shared machine does not decide a ratio."""
    runs = sorted((one_run(tracker, profile) for _ in range(repeat)), key=lambda r: r[1])
    return runs[len(runs) // 2]


def experiment_wall_s(replicates: int, jobs: int, shared: bool = True) -> tuple[int, float, float]:
    """(runs, wall s, simulated s in all) of the protocol with ``replicates`` replicates of each combination
    and scheme; ``shared`` off: every run from its own start (``--no-shared-starts``; a tree older than
    ``runs.branching`` always runs them so)."""
    spec = load_experiment(ROOT / "runs/experiments/lamp.toml", [f"replicates={replicates}"])
    alone = {} if shared else {"share_starts": False}  # (only then: an older tree's runner lacks the argument)
    with tempfile.TemporaryDirectory() as tmp:
        summary = run_experiment(spec, Path(tmp) / "lamp", jobs=jobs, progress=False, **alone)
    return summary.ran, summary.wall_s, summary.sim_s


def protocol_wall_s(subset: int, full: bool, jobs: int,
                    shared: bool = True) -> tuple[int, float, float, float, float]:
    """(runs, measured wall s, wall s for all 800 runs, the linear extrapolation, simulated s per run of the
    runs made): measured with ``full``; else from two subsets, ``subset`` runs and twice as many, as a fixed
    cost (the worker pool's start, its kernels' loading, the last runs' tail on fewer cores than jobs) paid
    once plus a cost per run, which the second subset's extra runs measure. The linear extrapolation (the
    first subset's wall times 800 / subset, what this script printed before) charges the fixed cost once per
    subset. Either assumes the subset's runs are as long in simulated time as the protocol's: a run lasts
    until its configurations form or time out, and the first replicates' were shorter than the average (the
    simulated seconds per run are printed to compare with ``--full``'s). ``shared``: as ``experiment_wall_s``."""
    if full:
        ran, wall, sim = experiment_wall_s(100, jobs, shared)
        return ran, wall, wall, wall, sim / ran
    replicates = max(1, subset // 8)
    ran, wall, _ = experiment_wall_s(replicates, jobs, shared)
    more, wall_more, sim_more = experiment_wall_s(2 * replicates, jobs, shared)
    if wall_more > wall:  # a fixed cost, and (wall_more - wall) for each replicate more
        total = wall + (wall_more - wall) * (100 - replicates) / replicates
    else:  # the machine sped up between them: no cost per run to tell apart
        total = wall_more * 100 / (2 * replicates)
    return ran + more, wall_more, total, wall * 100 / replicates, sim_more / more


def in_tree(tree: Path, body: str, python: str = sys.executable) -> dict:
    """Run ``body`` (Python with this script imported as ``bench``; it prints one JSON line last) in a fresh
    ``python`` process on another checkout, and return that line."""
    code = (f"import json, sys; sys.argv = ['lamp']; sys.path.insert(0, {str(tree)!r}); "
            f"sys.path.insert(0, {str(Path(__file__).parent)!r}); import lamp as bench; " + body)
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([python, "-c", code], capture_output=True, text=True, check=True, cwd=tree, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def tree_rates(tree: Path, repeat: int, python: str = sys.executable) -> dict:
    """One lamp run's rtf on ``tree`` under ``python`` (e-puck and generic profiles, each the median of
    ``repeat``)."""
    return in_tree(tree, "bench.one_run('analytic', 'generic'); "  # untimed: loads or compiles that tree's kernels
                         f"sim, wall, _, _ = bench.median_run({repeat}, 'analytic', 'generic'); "
                         f"sim_e, wall_e, _, _ = bench.median_run({repeat}, 'analytic'); "
                         "print(json.dumps(dict(rtf_generic=sim / wall, rtf=sim_e / wall_e)))", python)


def tree_protocol_s(tree: Path, subset: int, full: bool, jobs: int, python: str = sys.executable) -> dict:
    """``protocol_wall_s`` on ``tree`` under ``python``, its kernels compiled first: a fresh worktree has no numba
    cache, and its workers would compile them inside the timed protocol (26 s for every kernel, measured here)."""
    in_tree(tree, "from runs.kernels import warm_all; warm_all(); print(json.dumps({}))", python)
    return in_tree(tree, f"ran, w, total, linear, _ = bench.protocol_wall_s({subset}, {full}, {jobs}); "
                         "print(json.dumps(dict(ran=ran, protocol_s=total, linear_s=linear)))", python)


def side_by_side(before: Path, rounds: int, repeat: int, python: str = sys.executable) -> list[tuple[dict, dict]]:
    """``rounds`` rounds of this tree's ``tree_rates`` and then ``before``'s (under ``python``), each in a fresh
    process: on a shared machine the speed drifts over minutes (by half, within one invocation here), so each
    ratio compares two measurements taken a minute apart rather than ten."""
    return [(tree_rates(ROOT, repeat), tree_rates(before, repeat, python)) for _ in range(rounds)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subset", type=int, default=16)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--full", action="store_true", help="run all 800 runs instead of extrapolating")
    parser.add_argument("--before", default=None, metavar="REV", help="also measure a worktree of this commit")
    parser.add_argument("--before-python", default=None, metavar="PY",
                        help="the before side's interpreter (another venv's python); without --before, on this tree")
    parser.add_argument("--rounds", type=int, default=3,
                        help="with --before: rounds of one-run rates, this tree and then the other, alternating")
    parser.add_argument("--repeat", type=int, default=3,
                        help="the analytic-tracker runs: the median of this many (the image run: once)")
    args = parser.parse_args()
    # imported here, not at the top: ``in_tree`` imports this module in older checkouts, which may lack them
    from runs.kernels import warm_all
    from testbed import floor_compiled, proximity_compiled, segment_query_compiled, sensing_compiled
    from testbed import world as world_module
    loaded_s = warm_all()  # numba and the compiled kernels, once per process: not in the rates
    print(f"compiled kernels loaded in {loaded_s:.2f} s (once per process)")
    sim_a, wall_a, status_a, layers = median_run(args.repeat, "analytic")
    sim_i, wall_i, status_i, _ = one_run("image")
    sim_g, wall_g, status_g, _ = median_run(args.repeat, "analytic", "generic")
    rtf_a, rtf_i, rtf_g = sim_a / wall_a, sim_i / wall_i, sim_g / wall_g
    print(f"one run, e-puck profile, analytic tracker: {sim_a:.1f} s simulated in {wall_a:.2f} s wall, "
          f"rtf {rtf_a:.0f} ({status_a})")
    within = {k: layers.pop(k) for k in ("agents", "pymunk")}
    layers["rest"] = wall_a - sum(layers.values())
    print("  by layer: " + ", ".join(f"{k} {v:.2f} s (alone rtf {sim_a / v:.0f})" for k, v in layers.items())
          + f"; rtf 200 needs the whole run in {sim_a / 200:.2f} s")
    if hasattr(world_module, "STEPS_IN_ONE_CALL"):  # pymunk's step is inside the one call: timed below
        print(f"  within them: the agents' own step {within['agents']:.2f} s")
    else:
        print(f"  within them: the agents' own step {within['agents']:.2f} s and pymunk's Space.step "
              f"{within['pymunk']:.2f} s: with nothing else, these two alone allow rtf "
              f"{sim_a / (within['agents'] + within['pymunk']):.0f}")
    print(f"one run, e-puck profile, image tracker:    {sim_i:.1f} s simulated in {wall_i:.2f} s wall, "
          f"rtf {rtf_i:.1f} ({status_i})")
    print(f"one run, generic radio, analytic tracker:  {sim_g:.1f} s simulated in {wall_g:.2f} s wall, "
          f"rtf {rtf_g:.0f} ({status_g})")
    print(f"analytic / image speed ratio: {rtf_a / rtf_i:.1f}; e-puck / generic: rtf {rtf_a / rtf_g:.2f}, "
          f"wall per run {wall_a / wall_g:.2f}")
    segment_query_compiled.enabled = proximity_compiled.enabled = floor_compiled.enabled = False
    sim_p, wall_p, _, _ = median_run(args.repeat, "analytic")
    segment_query_compiled.enabled = proximity_compiled.enabled = floor_compiled.enabled = True
    print(f"one run, e-puck profile, IR sweeps by pymunk's queries, readings by np.interp, floor in Python (the "
          f"compiled sensing paths off): rtf "
          f"{sim_p / wall_p:.0f}; compiled / pymunk {rtf_a / (sim_p / wall_p):.2f}"
          + ("" if sim_p == sim_a else " (NOT the same run: the simulated times differ)"))
    sensing_compiled.enabled = False
    sim_s, wall_s, _, _ = median_run(args.repeat, "analytic")
    sensing_compiled.enabled = True
    print(f"one run, e-puck profile, each sensor's compiled loop called on its own (sensing_compiled off): rtf "
          f"{sim_s / wall_s:.0f}; one call / one each {rtf_a / (sim_s / wall_s):.2f}"
          + ("" if sim_s == sim_a else " (NOT the same run: the simulated times differ)"))
    if hasattr(world_module, "STEPS_IN_ONE_CALL"):
        world_module.STEPS_IN_ONE_CALL = False
        sim_j, wall_j, _, layers_j = median_run(args.repeat, "analytic")
        world_module.STEPS_IN_ONE_CALL = True
        print(f"one run, e-puck profile, the joint drive's steps one by one through pymunk's Space.step "
              f"(World.steps_in_one_call off): rtf {sim_j / wall_j:.0f}, physics {layers_j['physics']:.2f} s "
              f"against {layers['physics']:.2f}; in one call / one by one: rtf {rtf_a / (sim_j / wall_j):.2f}"
              + ("" if sim_j == sim_a else " (NOT the same run: the simulated times differ)"))
        print(f"  within that run: pymunk's Space.step {layers_j['pymunk']:.2f} s (in one call, Chipmunk's step "
              f"is inside the physics layer's call); with the agents' own step ({within['agents']:.2f} s), these "
              f"two alone allow rtf {sim_a / (within['agents'] + layers_j['pymunk']):.0f}")
    kind = "measured" if args.full else "extrapolated"
    totals: dict[bool, float] = {}
    for shared in (True, False):
        ran, wall, total, linear, sim_per_run = protocol_wall_s(args.subset, args.full, args.jobs, shared)
        how = ("runs sharing their starts (runs.branching)" if shared else
               "every run from its own start (--no-shared-starts), just after")
        if args.full:
            print(f"protocol, {how}: {ran} runs in {wall:.1f} s with --jobs {args.jobs}, measured "
                  f"({total / 60:.1f} min); {sim_per_run:.1f} s simulated per run")
        else:
            print(f"protocol, {how}: {ran} runs ({args.subset} and then {ran - args.subset}) with --jobs "
                  f"{args.jobs}, the second in {wall:.1f} s, {sim_per_run:.1f} s simulated per run; 800 runs "
                  f"extrapolated (a fixed cost and one per run, as long as these): {total:.0f} s "
                  f"({total / 60:.1f} min); linearly from the first subset: {linear:.0f} s")
        totals[shared] = total
    print(f"  alone / shared protocol wall: {totals[False] / totals[True]:.2f}")
    total = totals[True]
    if args.before or args.before_python:
        python = args.before_python or sys.executable
        label = (args.before or "this tree") + (f" under {python}" if args.before_python else "")
        with tempfile.TemporaryDirectory() as tmp:
            tree = Path(tmp) / "before" if args.before else ROOT
            if args.before:
                subprocess.run(["git", "worktree", "add", "--detach", "-q", str(tree), args.before], cwd=ROOT,
                               check=True)
            try:
                old_protocol = tree_protocol_s(tree, args.subset, args.full, args.jobs, python)  # just after
                rounds = side_by_side(tree, args.rounds, args.repeat, python)
            finally:
                if args.before:
                    subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT, check=True)
        how = (f"measured: {old_protocol['ran']} runs in {old_protocol['protocol_s']:.0f} s" if args.full else
               f"extrapolated from {old_protocol['ran']}: {old_protocol['protocol_s']:.0f} s (linearly "
               f"{old_protocol['linear_s']:.0f} s)")
        print(f"before ({label}): protocol {how}, just after this tree's; after/before protocol wall "
              f"{total / old_protocol['protocol_s']:.2f}")
        for k, (new, old) in enumerate(rounds):
            print(f"  round {k + 1}, one run each, this tree then {label}: rtf {new['rtf']:.0f} vs "
                  f"{old['rtf']:.0f} (e-puck, {new['rtf'] / old['rtf']:.2f}), {new['rtf_generic']:.0f} vs "
                  f"{old['rtf_generic']:.0f} (generic, {new['rtf_generic'] / old['rtf_generic']:.2f})")
        ratios = sorted(new["rtf"] / old["rtf"] for new, old in rounds)
        generic = sorted(new["rtf_generic"] / old["rtf_generic"] for new, old in rounds)
        print(f"after/before, one run, median of {len(rounds)} rounds: rtf {ratios[len(ratios) // 2]:.2f} (e-puck), "
              f"{generic[len(generic) // 2]:.2f} (generic)")
    print(f"rtf_analytic={rtf_a:.0f} rtf_image={rtf_i:.1f} rtf_generic={rtf_g:.0f} speed_ratio={rtf_a / rtf_i:.1f} "
          f"runs={ran} jobs={args.jobs} protocol_wall_s_{kind}={total:.0f} alone_wall_s_{kind}={totals[False]:.0f}")


if __name__ == "__main__":
    main()
