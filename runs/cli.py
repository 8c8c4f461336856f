"""The ``testbed`` command line.

Bad input prints one line naming the field and what is allowed, writes
nothing, and exits with status 2. A command that measures something ends its
output with one line of ``key=value`` pairs.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from runs.spec import SpecError

EXIT_USAGE = 2


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own errors: one line, status 2
        self.exit(EXIT_USAGE, f"error: {message} (see {self.prog} --help)\n")


def canonical_command(args: argparse.Namespace) -> list[str]:
    """The part of the command line that determines the results (not --out, --jobs, --no-shared-starts)."""
    cmd = ["testbed", "run", Path(args.experiment).name]
    if args.runs is not None:
        cmd += ["--runs", str(args.runs)]
    if args.seed is not None:
        cmd += ["--seed", str(args.seed)]
    for item in args.set:
        cmd += ["--set", item]
    return cmd


def cmd_run(args: argparse.Namespace) -> int:
    from runs.runner import run_experiment, second_interrupt_exits
    from runs.spec import load_experiment

    if args.jobs is not None and args.jobs < 1:
        raise SpecError("--jobs", "must be at least 1")
    cluster = args.scheduler is not None or args.dask_local is not None
    if cluster and args.jobs is not None:
        raise SpecError("--jobs", "is for local processes; with --scheduler or --dask-local the workers run the runs")
    if args.scheduler is not None and "://" not in args.scheduler:
        raise SpecError("--scheduler", "expected a Dask scheduler address such as tcp://192.0.2.10:8786")
    spec = load_experiment(Path(args.experiment), args.set, seed=args.seed, max_runs=args.runs)
    out = Path(args.out) if args.out else Path("results") / spec.name
    backend = None
    if cluster:
        from runs.cluster import DaskRuns
        backend = DaskRuns(scheduler=args.scheduler, local_workers=args.dask_local)
    interrupt = {"signal": 0}
    try:
        with second_interrupt_exits() as interrupt:
            summary = run_experiment(spec, out, jobs=args.jobs, command=canonical_command(args),
                                     progress=not args.quiet, backend=backend,
                                     share_starts=not args.no_shared_starts)
    except KeyboardInterrupt as e:
        done = f"{e.finished} of {e.total} runs finished and kept" if hasattr(e, "finished") else "finished runs kept"
        print(f"interrupted: {done} in {out} (their tables written); rerun the same command to resume",
              file=sys.stderr)
        return 128 + (interrupt["signal"] or signal.SIGINT)
    print(f"results in {out}")
    print(summary.line())
    return 0


def cmd_live(args: argparse.Namespace) -> int:
    from runs.live import run_live
    from runs.scenarios import expand, get_scenario
    from runs.spec import load_experiment

    if args.factor <= 0:
        raise SpecError("--factor", "must be positive")
    if not args.listen.startswith(("tcp/", "udp/", "tls/", "quic/", "unixsock-stream/")):
        raise SpecError("--listen", "expected a zenoh endpoint such as tcp/127.0.0.1:7447")
    spec = load_experiment(Path(args.experiment), args.set, seed=args.seed)
    runs = {r.run_id: r for r in expand(spec)}
    if args.run not in runs:
        raise SpecError("--run", f"no run {args.run!r}; runs are {min(runs)} to {max(runs)}")
    refusal = getattr(get_scenario(spec.scenario), "live_refusal", lambda p: None)(runs[args.run].params)
    if refusal:
        field, why = refusal.split(": ", 1)
        raise SpecError(field, why)
    out = Path(args.out)
    result = run_live(runs[args.run], out, args.listen, agents=args.agents, deadline_s=args.deadline_s,
                      startup_timeout_s=args.startup_timeout_s, spec=spec, mode=args.mode, factor=args.factor,
                      user=args.user, password=args.password, config_file=args.zenoh_config,
                      swistrack_port=args.swistrack_port, view_port=args.view,
                      command=["testbed", "live", Path(args.experiment).name, "--run", args.run, *(
                          x for item in args.set for x in ("--set", item))])
    counts = " ".join(f"{k}={v}" for k, v in sorted(result.counters.items()))
    print(f"results in {out}")
    print(f"status={result.summary_status} lost_agents={len(result.lost)} {counts}".strip())
    if result.summary_status == "error":
        print(f"error: the live run failed: {result.reason} (logs/{args.run}.log in {out})", file=sys.stderr)
        return EXIT_USAGE
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from runs.view.server import ViewServer

    if (args.results is None) == (args.session is None):
        raise SpecError("DIR/--session", "give a results folder to replay (DIR --run ID) or a live session "
                        "(--session S --connect ENDPOINT), not both")
    if args.session is not None:
        from runs.view.live_source import LiveSource

        source, live = LiveSource(args.session, args.connect, timeout_s=args.timeout_s), True
    else:
        from runs.view.replay import Replay

        source, live = Replay(Path(args.results), args.run), False
    server = ViewServer(source, live, args.host, args.port)
    print(f"view at {server.url} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        return 130
    finally:
        server.close()
        if live:
            source.close()


def cmd_agent(args: argparse.Namespace) -> int:
    from agents.__main__ import main as agent_main

    return agent_main(args.rest, prog="testbed agent")


def cmd_bridge(args: argparse.Namespace) -> int:
    from agents import CONTROLLERS
    from agents.bridges.base import BridgeHub, run_bridge
    from runs.live import testbed_command
    from testbed.platforms import EPUCK, THYMIO_II

    if args.controller not in CONTROLLERS:
        raise SpecError("--controller", f"unknown controller; known: {', '.join(sorted(CONTROLLERS))}")
    if args.robot_kind == "epuck2":
        from agents.bridges.epuck2 import TCP_PORT, Epuck2
        try:
            robot = Epuck2(args.host, args.port or TCP_PORT)
        except OSError as e:
            where = f"{args.host}:{args.port or TCP_PORT}"
            raise SpecError("--host", f"cannot reach the e-puck2 at {where} ({e})") from None
        hub = BridgeHub(args.robot, args.controller, {}, EPUCK.spec, args.listen)

        def run() -> int:
            try:
                return run_bridge(hub, robot.read, robot.write, args.duration_s)
            finally:
                robot.close()
    else:
        from agents.bridges.thymio import TDM_PORT, check_reachable, run_thymio_bridge
        try:
            check_reachable(args.host, args.port or TDM_PORT)
        except OSError as e:
            where = f"{args.host}:{args.port or TDM_PORT}"
            raise SpecError("--host", f"cannot reach the Thymio Device Manager at {where} ({e})") from None
        hub = BridgeHub(args.robot, args.controller, {}, THYMIO_II.spec, args.listen)

        def run() -> int:
            return run_thymio_bridge(hub, args.host, args.port or TDM_PORT, args.duration_s)
    print(f"bridge for the {args.robot_kind} at {args.host}: start its agent with", flush=True)
    print("  " + hub.agent_command(args.listen, testbed_command()), flush=True)
    try:
        ticks = run()
    except KeyboardInterrupt:
        ticks = -1
    finally:
        hub.close()
    counts = " ".join(f"{k}={v}" for k, v in sorted(hub.counters.items()))
    print(f"ticks={ticks} {counts}".strip())
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from runs.render import render_mp4, render_png

    out = Path(args.out)
    if out.suffix == ".png":
        render_png(Path(args.results), args.run, out)
        print(f"wrote {out}")
    elif out.suffix in (".mp4", ".webm"):
        if not 0 < args.speed <= 1000:
            raise SpecError("--speed", "must be above 0 and at most 1000 (times simulated time)")
        frames, codec = render_mp4(Path(args.results), args.run, out, speed=args.speed)
        print(f"wrote {out} ({codec})")
        if codec == "mp4v":
            print("note: this OpenCV build has no H.264 encoder; the MP4 is MPEG-4 part 2, which VLC plays and "
                  "browsers do not: write FILE.webm (VP9) for a browser", file=sys.stderr)
        print(f"frames={frames} speed={args.speed:g} codec={codec}")
    else:
        raise SpecError("--out", "must end in .png, .mp4 or .webm")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from runs.plots import plot

    out = Path(args.out)
    if out.suffix != ".png":
        raise SpecError("--out", "must end in .png")
    plot(Path(args.results), out)
    print(f"wrote {out}")
    return 0


def cmd_radio_fit(args: argparse.Namespace) -> int:
    import csv

    from radio import phy
    from radio.config import RadioConfig
    from radio.fit import fit_range_test
    from runs.results import write_toml

    path = Path(args.measured)
    if not path.exists():
        raise SpecError("MEASURED.csv", f"no such file: {path}")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SpecError("MEASURED.csv", "has no rows")
    columns = set(rows[0])
    power_column = "tx_power_dbm" if "tx_power_dbm" in columns else "pa_level" if "pa_level" in columns else None
    distance_column = "distance_to_transmitter_m" if "distance_to_transmitter_m" in columns else "distance_m"
    missing = {distance_column, "sent", "received"} - columns
    if missing or power_column is None:
        raise SpecError("MEASURED.csv", "needs columns distance_to_transmitter_m (or distance_m), sent, received "
                        f"and tx_power_dbm or pa_level; missing {', '.join(sorted(missing)) or 'a power column'}")
    try:
        distance = [float(r[distance_column]) for r in rows]
        power = [float(r[power_column]) if power_column == "tx_power_dbm" else phy.pa_level_dbm(int(r["pa_level"]))
                 for r in rows]
        sent = [int(r["sent"]) for r in rows]
        received = [int(r["received"]) for r in rows]
    except ValueError as e:
        raise SpecError("MEASURED.csv", f"bad value: {e}") from None
    if any(d <= 0 for d in distance) or any(not 0 <= r <= s for r, s in zip(received, sent, strict=True)):
        raise SpecError("MEASURED.csv", "distances must be positive and 0 <= received <= sent")
    if not 0 <= args.bootstrap <= 10_000 or args.bootstrap == 1:
        raise SpecError("--bootstrap", "must be 0 (standard errors from the information matrix) or 2 to 10000")
    if not 0 <= args.payload_bytes <= phy.MAX_PAYLOAD_BYTES:
        raise SpecError("--payload-bytes", f"must be between 0 and {phy.MAX_PAYLOAD_BYTES} (an 802.15.4 frame's "
                        "payload)")
    noise_figure = RadioConfig().noise_figure_db if args.noise_figure_db is None else args.noise_figure_db
    try:
        links = [r["link"] for r in rows] if "link" in columns else None
        fit = fit_range_test(distance, power, sent, received, noise_figure, phy.psdu_bytes(args.payload_bytes),
                             link=links, bootstrap=args.bootstrap)
    except ValueError as e:
        raise SpecError("MEASURED.csv", str(e)) from None
    out = Path(args.out)
    write_toml(out, {"radio": fit.as_config()})
    print(f"wrote {out}: load it with --set params.radio_file={out}")
    se = fit.standard_errors
    for name, value in fit.as_config().items():
        print(f"  {name:<20} {value:9.4f} +- {se[name]:.4f} (standard error{', bootstrap' if args.bootstrap else ''})")
    print("  reference_loss_db is between the radios tested, their antenna and board gains included: load the "
          "file over a profile whose tx_gain_db and rx_gain_db are 0 (generic)")
    print(f"path_loss_exponent={fit.path_loss_exponent:.4f} path_loss_exponent_se={se['path_loss_exponent']:.4f} "
          f"reference_loss_db={fit.reference_loss_db:.3f} reference_loss_db_se={se['reference_loss_db']:.3f} "
          f"shadowing_sigma_db={fit.shadowing_sigma_db:.4f} shadowing_sigma_db_se={se['shadowing_sigma_db']:.4f} "
          f"fading_sigma_db={fit.fading_sigma_db:.4f} fading_sigma_db_se={se['fading_sigma_db']:.4f} "
          f"threshold_dbm={fit.threshold_dbm:.2f} links={fit.links}")
    return 0


def cmd_radio_calibrate(args: argparse.Namespace) -> int:
    import math

    from runs.radio_calibration import Candidate, Evaluation, calibrate, profile_text, side_reception, write_profiles
    from runs.results import atomic_write
    from runs.runner import run_experiment
    from runs.scenarios.lamp import LampParams, packet_layout
    from runs.spec import load_experiment

    if args.runs < 4:
        raise SpecError("--runs", "must be at least 4 (one per combination of shapes)")
    if args.jobs is not None and args.jobs < 1:
        raise SpecError("--jobs", "must be at least 1")
    for name in ("far", "near"):
        if not 0 < getattr(args, name) < 1:
            raise SpecError(f"--{name}", "must be a reception ratio between 0 and 1 (exclusive)")
    if not args.near > args.far:
        raise SpecError("--near", "must be above --far (the near side receives more)")
    if not 0 < args.tolerance < 0.5 or args.iterations < 1:
        raise SpecError("--tolerance/--iterations", "need 0 < tolerance < 0.5 and at least one iteration")
    work, out_dir = Path(args.work), Path(args.out_dir)
    replicates = math.ceil(args.runs / 4)
    targets = {"far": args.far, "near": args.near}
    base = ["grid.scheme=[\"direct\"]", f"replicates={replicates}"]
    spec = load_experiment(Path(args.experiment), base)  # a bad experiment: one line before anything is written

    def evaluate(candidate: Candidate, k: int) -> Evaluation:
        profile = work / f"candidate_{k}.toml"
        atomic_write(profile, profile_text(candidate, False, {"candidate": k}).encode())
        spec = load_experiment(Path(args.experiment), [*base, f"params.radio_profile={str(profile)!r}"])
        folder = work / f"iteration_{k}"
        run_experiment(spec, folder, jobs=args.jobs, command=["testbed", "radio", "calibrate", f"iteration {k}"],
                       progress=not args.quiet)
        reception, counted = side_reception(folder / "runs.csv")
        return Evaluation(candidate, reception, counted)

    fields = LampParams.model_fields
    resolution_m, margin_m = (float(spec.params.get(name, fields[name].default))
                              for name in ("packet_resolution_m", "packet_margin_m"))
    payload = packet_layout(resolution_m, margin_m).size_bytes(int(spec.params.get("robots", 10)))
    best, history = calibrate(evaluate, targets, args.tolerance, args.iterations, payload_bytes=payload)
    written = write_profiles(best, targets, {
        "experiment": Path(args.experiment).name, "scheme": "direct", "runs": 4 * replicates,
        "seed": spec.seed, "evaluations": len(history),
        "command": f"testbed radio calibrate --runs {args.runs} --far {args.far} --near {args.near}"}, out_dir)
    res = best.residuals(targets)
    print("wrote " + ", ".join(str(p) for p in written))
    print(f"rx_gain_db={best.candidate.rx_gain_db:.3f} fading_sigma_db={best.candidate.fading_sigma_db:.3f} "
          f"far={best.reception['far']:.4f} near={best.reception['near']:.4f} residual_far={res['far']:+.4f} "
          f"residual_near={res['near']:+.4f} runs={4 * replicates} evaluations={len(history)}")
    return 0


FEW_SAMPLES = 100
"""Below this many robot-frames a measured probability is a guess (a 95 % interval about +-0.1 wide)."""


def cmd_tracker_calibrate(args: argparse.Namespace) -> int:
    from runs.tracker_calibration import calibrate
    from tracker.camera import Camera

    run_dir = Path(args.run) if args.run else None
    if run_dir is not None and not (run_dir / "experiment.toml").exists():
        raise SpecError("--run", f"{run_dir} is not a results folder (no experiment.toml)")
    if args.width <= 0 or args.height <= 0:
        raise SpecError("--width/--height", "must be positive")
    out = Path(args.out)
    camera = Camera(width_px=args.width, height_px=args.height)
    errors, _params = calibrate(run_dir, out, run_id=args.run_id, camera=camera, marker=args.marker,
                               latency_s=args.latency_s)
    print(f"wrote {out / 'tracker_model.toml'} and {out / 'tracker_errors.csv.gz'}")
    for name, samples in (("dropout_prob", errors.clear_samples), ("contact_dropout_prob", errors.contact_samples)):
        if samples < FEW_SAMPLES:
            print(f"warning: {name} rests on {samples} robot-frames (under {FEW_SAMPLES}); measure on a longer or "
                  "denser run (--run) before trusting it", file=sys.stderr)
    print(f"frames={errors.frames} rms_error_m={errors.rms_error_m:.6f} position_sigma_m={errors.position_sigma_m:.6f} "
          f"dropout_prob={errors.dropout_prob:.4f} contact_dropout_prob={errors.contact_dropout_prob:.4f} "
          f"id_swaps={errors.id_swaps} merged_blobs={errors.merged_blobs} fps={errors.fps:.1f} "
          f"clear_samples={errors.clear_samples} contact_samples={errors.contact_samples}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="testbed", description="Networked multi-robot testbed.")
    verbs = parser.add_subparsers(dest="verb", required=True, parser_class=Parser)

    run = verbs.add_parser("run", help="run an experiment into a results folder",
                           description="Run every run of EXPERIMENT.toml (resumes an interrupted folder).")
    run.add_argument("experiment", metavar="EXPERIMENT.toml")
    run.add_argument("--out", metavar="DIR", help="results folder (default results/<name>)")
    run.add_argument("--jobs", type=int, default=None, help=f"parallel processes (default {os.cpu_count()})")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on a Dask cluster, e.g. tcp://192.0.2.10:8786 (needs the dask extra)")
    where.add_argument("--dask-local", type=int, default=None, metavar="N",
                       help="run on a Dask LocalCluster of N worker processes")
    run.add_argument("--runs", type=int, default=None, metavar="N",
                     help="run only N runs, spread over the grid (replicate 0 of every grid point first); a larger "
                          "N, or none, extends the folder")
    run.add_argument("--seed", type=int, default=None, metavar="S", help="override the root seed")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a spec value, e.g. params.robots=5 or duration_s=60")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--no-shared-starts", action="store_true",
                     help="simulate every run from its own start (by default, runs that differ only in parameters "
                          "their scenario reads late, such as the lamp's first and second configurations, are "
                          "simulated once up to that moment; the results are the same)")
    run.set_defaults(func=cmd_run)

    live = verbs.add_parser("live", help="run one run with each robot's agent in its own process over zenoh",
                            description="Run one run of EXPERIMENT.toml live: agents are separate processes "
                                        "(spawned, or started elsewhere with 'testbed agent') talking over zenoh.")
    live.add_argument("experiment", metavar="EXPERIMENT.toml")
    live.add_argument("--out", required=True, metavar="DIR")
    live.add_argument("--run", default="0000", metavar="ID")
    live.add_argument("--agents", choices=("spawn", "external"), default="spawn")
    live.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    live.add_argument("--listen", default="tcp/127.0.0.1:7447", metavar="ENDPOINT")
    live.add_argument("--factor", type=float, default=1.0, help="realtime: simulated seconds per wall second")
    live.add_argument("--deadline-s", type=float, default=2.0, help="wall-clock wait for an action (lockstep)")
    live.add_argument("--user", default=None, help="zenoh user (usrpwd authentication; agents pass the same)")
    live.add_argument("--password", default=None)
    live.add_argument("--zenoh-config", default=None, metavar="FILE", help="a zenoh JSON5 config (e.g. TLS)")
    live.add_argument("--swistrack-port", type=int, default=None, metavar="PORT",
                      help="also serve the tracker in SwisTrack's TCP protocol on loopback (SwisTrack: 3000)")
    live.add_argument("--startup-timeout-s", type=float, default=60.0)
    live.add_argument("--view", type=int, default=None, metavar="PORT",
                      help="serve a page that follows the run at http://127.0.0.1:PORT/ (0: any free port)")
    live.add_argument("--seed", type=int, default=None)
    live.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    live.set_defaults(func=cmd_live)

    view = verbs.add_parser("view", help="watch a run in a browser: replay a results folder, or follow a live run",
                            description="testbed view DIR --run ID replays a recorded run (its trajectories and, "
                                        "if recorded, its message log); testbed view --session S --connect "
                                        "ENDPOINT follows a live run. Serves a page on loopback; read-only.")
    view.add_argument("results", nargs="?", default=None, metavar="DIR")
    view.add_argument("--run", default="0000", metavar="ID")
    view.add_argument("--session", default=None, help="a live run's session id (testbed live prints it)")
    view.add_argument("--connect", default="tcp/127.0.0.1:7447", metavar="ENDPOINT")
    view.add_argument("--host", default="127.0.0.1", help="address to serve on (default loopback)")
    view.add_argument("--port", type=int, default=8050)
    view.add_argument("--timeout-s", type=float, default=30.0, help="how long to wait for a live emulator")
    view.set_defaults(func=cmd_view)

    agent = verbs.add_parser("agent", help="run one robot's controller against a live emulator or a bridge",
                             description="testbed agent NAME --robot ID --session S --connect ENDPOINT",
                             add_help=False)
    agent.add_argument("rest", nargs=argparse.REMAINDER)
    agent.set_defaults(func=cmd_agent)

    bridge = verbs.add_parser("bridge", help="put a real robot on the live-mode keys (e-puck2, Thymio II)",
                              description="Connect to a real robot (an e-puck2 over its Wi-Fi TCP protocol, or a "
                                          "Thymio II through the Thymio Device Manager) and present it on zenoh "
                                          "exactly as the emulator presents a robot, so 'testbed agent' drives it "
                                          "unchanged.")
    bridge.add_argument("robot_kind", choices=("epuck2", "thymio"))
    bridge.add_argument("--host", required=True, help="the e-puck2's IP address, or the TDM's host")
    bridge.add_argument("--port", type=int, default=None, help="TCP port (default 1000 e-puck2, 8596 TDM)")
    bridge.add_argument("--robot", type=int, default=0, metavar="ID")
    bridge.add_argument("--controller", default="avoid")
    bridge.add_argument("--listen", default="tcp/127.0.0.1:7447", metavar="ENDPOINT")
    bridge.add_argument("--duration-s", type=float, default=None, help="stop after this long (default: Ctrl-C)")
    bridge.set_defaults(func=cmd_bridge)

    render = verbs.add_parser("render", help="draw a run's trajectories (PNG) or replay it (WebM, MP4)",
                              description="Render one run of a results folder.")
    render.add_argument("results", metavar="DIR")
    render.add_argument("--run", required=True, metavar="ID", help="run id, e.g. 0000")
    render.add_argument("--out", required=True, metavar="FILE",
                        help="FILE.png, FILE.webm (VP9: plays in browsers) or FILE.mp4")
    render.add_argument("--speed", type=float, default=1.0, help="video played this many times faster than "
                        "simulated time (default 1)")
    render.set_defaults(func=cmd_render)

    plot = verbs.add_parser("plot", help="summary plot of a results folder (PNG)",
                            description="Draw the scenario's summary plot (lamp: completion times per combination "
                                        "and test class, direct against relayed; reception ratios).")
    plot.add_argument("results", metavar="DIR")
    plot.add_argument("--out", required=True, metavar="FILE.png")
    plot.set_defaults(func=cmd_plot)

    radio = verbs.add_parser("radio", help="radio tools", description="Radio calibration tools.")
    radio_verbs = radio.add_subparsers(dest="radio_verb", required=True, parser_class=Parser)
    fit = radio_verbs.add_parser(
        "fit", help="fit path loss and shadowing to a measured range test",
        description="Estimate the path-loss exponent, reference loss and shadowing sigma from a range test "
                    "(columns distance_to_transmitter_m or distance_m, sent, received and tx_power_dbm or "
                    "pa_level, e.g. a range_test robots.csv) by probit regression, and write a parameter file "
                    "the radio loads.")
    fit.add_argument("measured", metavar="MEASURED.csv")
    fit.add_argument("--out", default="radio.toml", metavar="FILE", help="parameter file (default radio.toml)")
    fit.add_argument("--payload-bytes", type=int, default=20, help="payload of the test packets (default 20)")
    fit.add_argument("--bootstrap", type=int, default=0, metavar="N",
                     help="standard errors from N refits on resampled links (default 0: from the information "
                          "matrix, too small when the fitted fading is near zero)")
    fit.add_argument("--noise-figure-db", type=float, default=None,
                     help="receiver noise figure (default: the CC2420 value the radio uses)")
    fit.set_defaults(func=cmd_radio_fit)
    rcal = radio_verbs.add_parser(
        "calibrate", help="fit the e-puck board profile to seed 002's reception figures (lamp runs)",
        description="Run the lamp scenario (direct dissemination) and fit the e-puck board profile's two free "
                    "parameters (receive loss, fading) to the reception of configurations far from and near the "
                    "basestation; writes radio/profiles/epuck_board.toml and epuck_board_reciprocal.toml.")
    rcal.add_argument("--experiment", default=str(Path(__file__).resolve().parent / "experiments/lamp.toml"),
                      help="the lamp experiment whose protocol is run (default runs/experiments/lamp.toml)")
    rcal.add_argument("--runs", type=int, default=100, help="runs per evaluation (default 100)")
    rcal.add_argument("--far", type=float, default=0.55, help="target reception far from the basestation (0.55)")
    rcal.add_argument("--near", type=float, default=0.67, help="target reception near the basestation (0.67)")
    rcal.add_argument("--tolerance", type=float, default=0.01, help="stop when both are this close (0.01)")
    rcal.add_argument("--iterations", type=int, default=6, help="evaluations at most (6)")
    rcal.add_argument("--jobs", type=int, default=None, help="local processes (default: one per core)")
    rcal.add_argument("--work", default="results/radio_calibration", help="folder for the evaluations' runs "
                      "(rerun to resume)")
    rcal.add_argument("--out-dir", default=str(Path(__file__).resolve().parents[1] / "radio/profiles"),
                      help="where the profiles are written (default radio/profiles)")
    rcal.add_argument("--quiet", action="store_true", help="no progress bar")
    rcal.set_defaults(func=cmd_radio_calibrate)

    tracker = verbs.add_parser("tracker", help="tracker tools", description="Tracker calibration tools.")
    tracker_verbs = tracker.add_subparsers(dest="tracker_verb", required=True, parser_class=Parser)
    cal = tracker_verbs.add_parser(
        "calibrate", help="measure the image pipeline and write the analytic model's parameters",
        description="Render every trajectory sample of a recorded run, run the SwisTrack-like pipeline on it, "
                    "compare with ground truth, and write tracker_model.toml for the analytic tracker. With no "
                    "--run, a default 10-robot run is simulated first.")
    cal.add_argument("--run", metavar="DIR", help="results folder with trajectories (default: simulate one)")
    cal.add_argument("--run-id", default="0000", metavar="ID")
    cal.add_argument("--out", default="results/tracker_calibration", metavar="DIR")
    cal.add_argument("--marker", choices=("disc", "patches", "aruco"), default="disc")
    cal.add_argument("--width", type=int, default=640)
    cal.add_argument("--height", type=int, default=480)
    cal.add_argument("--latency-s", type=float, default=0.1, help="latency to write into the model (default 0.1)")
    cal.set_defaults(func=cmd_tracker_calibrate)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["agent"]:  # its own parser, -h and --help included (argparse's REMAINDER would eat them)
        from agents.__main__ import main as agent_main

        return agent_main(argv[1:], prog="testbed agent")
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except SpecError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as e:  # the filesystem or the network said no: one line, not a traceback
        where = f"{e.filename}: " if e.filename else ""
        print(f"error: {where}{e.strerror or e}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as e:  # zenoh said no (a port in use, a bad endpoint): one line
        from agents.runtime import zenoh_refusal

        line = zenoh_refusal(e)
        if line is None:
            raise
        print(f"error: {line}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
