"""Summary plots of a results folder (``testbed plot``)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd

from runs.lamp_analysis import completion_times
from runs.results import atomic_write, read_results
from runs.spec import SpecError


def _save(fig, out: Path, dpi: int) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    image = io.BytesIO()
    fig.savefig(image, dpi=dpi, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    atomic_write(out, image.getvalue())  # a reader never sees half a figure


def lamp_reception_points(runs: pd.DataFrame, robots: pd.DataFrame) -> pd.DataFrame:
    """One row per robot, run and configuration phase: its reception in the phase, its mean distance to the
    basestation then, the side of the table the phase's configuration is on, and the scheme."""
    rows = []
    merged = robots.merge(runs[["run_id", "scheme", "class1_side", "class2_side"]], on="run_id")
    for phase in ("class1", "class2"):
        part = merged[["run_id", "robot", "scheme", f"{phase}_side", f"reception_{phase}",
                       f"{phase}_mean_distance_to_basestation_m"]].dropna()
        part.columns = ["run_id", "robot", "scheme", "side", "reception", "distance_to_basestation_m"]
        rows.append(part.assign(phase=phase))
    return pd.concat(rows, ignore_index=True)


def plot_lamp(results: Path, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs, robots = read_results(results)
    summary = completion_times(runs)
    fig = plt.figure(figsize=(13, 8.4))
    grid = fig.add_gridspec(2, 2, height_ratios=[1, 1], width_ratios=[3, 2])
    ax = fig.add_subplot(grid[0, :])
    groups = [(c, k) for c in sorted(summary.combination.unique()) for k in ("class 1", "class 2")]
    x = np.arange(len(groups))
    for offset, (scheme, colour) in zip((-0.2, 0.2), (("direct", "#4c72b0"), ("relayed", "#dd8452")), strict=True):
        rows = [summary[(summary.combination == c) & (summary.test_class == k) & (summary.scheme == scheme)]
                for c, k in groups]
        means = [r["mean"].iloc[0] if len(r) else np.nan for r in rows]
        stds = [r["std"].iloc[0] if len(r) else np.nan for r in rows]
        ax.bar(x + offset, means, 0.4, yerr=np.nan_to_num(stds), capsize=3, color=colour, label=scheme)
    ax.set_xticks(x, [f"{c}\n{k}" for c, k in groups], fontsize=8)
    ax.set_ylabel("time to complete (s)")
    done = runs.groupby("scheme").status.apply(lambda s: (s == "ok").mean())
    ax.set_title("Completion time (class 1: random -> first shape; class 2: first -> second, 60 cm over), mean and "
                 "std over completed phases; " + ", ".join(f"{k}: {v:.0%} of runs complete" for k, v in done.items())
                 + "\nclass 1 does not depend on the second shape and replicate k has one seed everywhere: "
                 "a -> b and a -> c show the same class 1 runs", fontsize=9)
    ax.legend()
    colours = {"far": "#c44e52", "near": "#55a868"}
    ax2 = fig.add_subplot(grid[1, 0])
    if {"reception_class1", "class1_side"} <= set(runs.columns):
        points = lamp_reception_points(runs, robots)
        for (scheme, side), part in points.groupby(["scheme", "side"]):
            ax2.scatter(part.distance_to_basestation_m, part.reception, s=6, alpha=0.35,
                        marker="o" if scheme == "direct" else "x", color=colours[side],
                        label=f"{scheme}, configuration on the {side} side")
        ax2.set_xlabel("robot's mean distance to the basestation during the phase (m)")
        ax2.set_ylabel("tracker packets received in the phase")
        ax2.set_ylim(-0.02, 1.02)
        ax2.legend(fontsize=7, markerscale=2)
        ax2.set_title("reception against distance: every robot of every run, per configuration phase", fontsize=9)
        ax3 = fig.add_subplot(grid[1, 1])
        means = points.groupby(["scheme", "side"]).reception.agg(["mean", "std"]).reset_index()
        labels = [f"{r.scheme}\n{r.side}" for r in means.itertuples()]
        ax3.bar(range(len(means)), means["mean"], yerr=means["std"], capsize=3,
                color=[colours[sd] for sd in means.side])
        ax3.set_xticks(range(len(means)), labels, fontsize=8)
        ax3.set_ylim(0, 1.02)
        ax3.set_ylabel("mean reception (robots, runs)")
        ax3.set_title("reception by scheme and side of the configuration", fontsize=9)
    fig.suptitle(f"{results.name}: {len(runs)} runs")
    _save(fig, out, dpi=110)


def plot_chain(results: Path, out: Path) -> None:
    """Seed 000's estimation error per robot against time, one panel per estimate run."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs, _ = read_results(results)
    runs = runs[runs["mode"] == "estimate"] if "mode" in runs else runs.iloc[0:0]
    if runs.empty:
        raise SpecError("DIR", f"{results} has no estimate runs to plot (chain_estimate.toml makes them)")
    varied = [c for c in ("path", "robots", "comm_every_steps", "sensor_sigma_m", "heading_noise_rad")
              if c in runs and runs[c].nunique() > 1]
    cols = min(4, len(runs))
    rows = -(-len(runs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.8 * rows), squeeze=False, sharey=True)
    for ax, (_, run) in zip(axes.flat, runs.iterrows(), strict=False):
        errors = pd.read_csv(results / "estimates" / f"{run.run_id}.csv")
        for k, group in errors.groupby("chain_index"):
            name = "Head" if k == run.robots else f"Follower {k - 1}"
            ax.plot(group.step, group.error_m, lw=0.8, label=name)
        ax.axhline(run.accuracy_m, color="k", ls="--", lw=0.8)
        ax.set_title("\n".join(", ".join(f"{c}={run[c]}" for c in varied[i:i + 2]) for i in range(0, len(varied), 2))
                     or f"run {run.run_id}", fontsize=7)
        ax.set_xlabel("step")
    for ax in axes.flat[len(runs):]:
        ax.axis("off")
    axes[0, 0].set_ylabel("error (m)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{results.name}: the Tail's estimation error (dashed: accuracy threshold)")
    _save(fig, out, dpi=100)


def plot_box(results: Path, out: Path) -> None:
    """Seed 003: every run's box path over the arena to its goal, and the completion times."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from runs.scenarios.box_transport import BOX_TRANSPORT

    runs, _ = read_results(results)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [2, 1]})
    colours = {"ok": "#4c72b0", "timeout": "#c44e52"}
    for _, run in runs.iterrows():
        params = BOX_TRANSPORT.Params(experiment=run.experiment)
        _, _, goal, _ = BOX_TRANSPORT.layout(params, BOX_TRANSPORT.layout_rng(int(run.seed)))
        ax.plot(*goal, marker="s", color="#55a868", ms=8)
        path = results / "trajectories" / f"{run.run_id}.csv.gz"
        if path.exists():
            box = pd.read_csv(path).query("robot == -1")
            ax.plot(box.x_m, box.y_m, lw=0.8, color=colours.get(run.status, "grey"))
            ax.plot(box.x_m.iloc[0], box.y_m.iloc[0], "k.", ms=4)
    length, width = BOX_TRANSPORT.arena_size(BOX_TRANSPORT.Params(experiment=runs.experiment.iloc[0]))
    ax.add_patch(plt.Rectangle((0, 0), length, width, fill=False, ls="--", color="k", lw=0.8))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("box centre paths (blue: reached the goal, red: timed out; green: goals)", fontsize=9)
    done = runs[runs.status == "ok"]
    ax2.hist(done.completion_time_s, bins=10, color="#4c72b0")
    ax2.set_xlabel("completion time (s)")
    ax2.set_title(f"{len(done)} of {len(runs)} reached the goal; path efficiency "
                  f"{done.path_efficiency.mean():.2f} (mean)", fontsize=9)
    fig.suptitle(f"{results.name}: {len(runs)} runs")
    _save(fig, out, dpi=110)


PLOTS = {"lamp": plot_lamp, "chain": plot_chain, "box_transport": plot_box}


def plot(results: Path, out: Path) -> None:
    runs_csv = results / "runs.csv"
    if not runs_csv.exists():
        raise SpecError("DIR", f"{results} has no runs.csv")
    scenario = pd.read_csv(runs_csv, usecols=["scenario"]).scenario.iloc[0]
    if scenario not in PLOTS:
        raise SpecError("DIR", f"no summary plot for scenario {scenario!r}; plots exist for {', '.join(PLOTS)}")
    PLOTS[scenario](results, out)
