"""``testbed radio calibrate``: fit the e-puck board profile to seed 002's reception figures.

Seed 002 reports (Sec. VI, withheld from our copy of the paper; the figures were given to us) that in
its lamp experiments the configurations on the side of the table far from the
corner basestation received 55 % of the position messages and those on the
near side 67 %. Those two numbers are all this fits, and they fit two free
parameters of the robots' profile:
- ``rx_gain_db``: the board's loss on receive (antenna and analog layout,
  footnote 6): it sets where on the reception curve the table sits;
- ``fading_sigma_db``: temporal fading (people in the room, robots moving
  through the multipath field): with the 4 dB static shadowing it sets how
  wide that curve is, and so how much the 0.4-0.6 m between the two sides
  changes reception.
Everything else is fixed from datasheets or the seed (radio/README.md,
"Profiles"). Nothing is fitted to a completion time.

Each evaluation runs the lamp scenario as the protocol does (direct
dissemination, the four combinations, ``runs`` runs, the same seeds each
time: common random numbers) and takes, per side, the mean over runs of the
mean reception of the phase whose configuration is on that side. The next
candidate comes from a probit reading of the results: on each side
z = Phi^-1(reception) is about (a_side + rx_gain) / sigma_total, with
sigma_total^2 = shadowing^2 + fading^2 + the PHY's own spread; one evaluation
gives a_far and a_near, and the targets then give rx_gain and sigma_total.
That reading is only roughly right (robots with poor static shadowing stall,
so the spread between the sides moves faster with fading than it predicts:
it overshot, 6.5 dB of fading to 2.8), so from the third evaluation on the
step is a secant one: an affine model of z per side through the last three
evaluations, solved for the targets.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import tomli_w

from radio import phy
from radio.fit import phy_threshold
from radio.profiles import PROFILE_DIR, profile_config
from runs.results import atomic_write
from runs.scenarios.lamp import LAMP, LampParams

TARGETS = {"far": 0.55, "near": 0.67}
"""Seed 002 Sec. VI: position messages received by configurations far from and near the basestation."""

_NORMAL = statistics.NormalDist()


@dataclass(frozen=True)
class Candidate:
    rx_gain_db: float
    fading_sigma_db: float


@dataclass(frozen=True)
class Evaluation:
    candidate: Candidate
    reception: dict[str, float]
    """Mean over runs of each side's reception."""
    runs: dict[str, int]
    """Runs that reached the phase on each side."""

    def residuals(self, targets: dict[str, float]) -> dict[str, float]:
        return {side: self.reception[side] - targets[side] for side in targets}

    def worst(self, targets: dict[str, float]) -> float:
        """The larger miss of the two sides."""
        return max(abs(v) for v in self.residuals(targets).values())


def probit(reception: float) -> float:
    """z = Phi^-1(reception), kept finite for a side that received everything or nothing."""
    return _NORMAL.inv_cdf(min(max(reception, 1e-3), 1 - 1e-3))


def profile_text(candidate: Candidate, reciprocal: bool, calibration: dict[str, object]) -> str:
    """The e-puck board profile with its sources; ``reciprocal``: the transmit side loses as much as the
    receive side (the alternative, ``epuck_board_reciprocal``)."""
    g, f = round(candidate.rx_gain_db, 2), round(candidate.fading_sigma_db, 2)
    tx = g if reciprocal else 0.0
    spread = math.hypot(4.0, f)  # the profile's static shadowing and fading together
    why_tx = ("# = rx_gain_db: the alternative in which the whole loss is reciprocal\n"
              "                              # (antenna), so a robot also transmits that much weaker;\n"
              "                              # see radio/README.md, Profiles"
              if reciprocal else
              "# the loss is taken on receive only (radio/README.md,\n"
              "                              # Profiles: seed 002's range test of\n"
              "                              # e-puck to e-puck links, Fig. 5, and Sec. V-B);\n"
              "                              # epuck_board_reciprocal is the alternative")
    lines = [
        "# The e-puck radio board of seed 002 (a CC2420 turret stacked on the e-puck) in the room of its lamp",
        "# experiments. Written by `testbed radio calibrate`: the two *calibrated* values were fitted to the",
        "# paper's reception figures (55 % far from the basestation, 67 % near it); every other value is fixed,",
        "# with its source. Regenerate, do not edit by hand (the [calibration] table says how it was made).",
        "",
        "[channel]",
        "path_loss_exponent = 3.0      # ns-3 and TOSSIM's indoor default; the two figures, 0.4-0.6 m apart on",
        "                              # a 2 m link, cannot identify it",
        "reference_loss_db = 46.68     # Friis at 1 m and 2.4 GHz (ns-3)",
        "reference_distance_m = 1.0",
        "shadowing_sigma_db = 4.0      # Castalia's default, static per link",
        "shadowing_symmetric = true",
        f"{f'fading_sigma_db = {f}':<30}# calibrated: per frame and link (people moving, robots moving through",
        "                              # the multipath field: at 2.4 GHz the fading decorrelates within about",
        "                              # 6 cm, an e-puck's travel between two 1 Hz packets)",
        "board_sigma_db = 0.0          # no separate board-to-board spread (the static shadowing carries it)",
        "noise_figure_db = 11.54       # CC2420 datasheet: -95 dBm sensitivity at 1 % PER, 20-byte PSDU",
        "cutoff_dbm = -135.0           # model, not hardware: "
        f"{(phy.thermal_noise_dbm(11.54) + 135.0) / spread:.1f} standard deviations of shadowing and fading",
        f"                              # ({spread:.1f} dB) under the noise floor, so that no frame the",
        "                              # model could still receive is cut (the generic -110 cut some at table",
        "                              # distances and biased `testbed radio fit`; radio/README.md)",
        "",
        "[node]",
        "tx_power_dbm = 0.0            # PA_LEVEL 31, TinyOS-2's default (seed 002 gives no setting for the lamp)",
        f"{f'tx_gain_db = {tx}':<30}{why_tx}",
        f"{f'rx_gain_db = {g}':<30}# calibrated: antenna and analog layout of the board (footnote 6)",
        "antenna_height_m = 0.05       # the turret sits on the e-puck, about 5 cm above the table",
        "tx_host_drop_prob = 0.0       # not identified by the two figures (a host-side drop lowers both sides",
        "rx_host_drop_prob = 0.0       # alike); fixed at 0 until someone measures the board's serial link",
        "",
    ]
    return "\n".join(lines) + "\n" + tomli_w.dumps({"calibration": calibration})


def side_reception(runs_csv: Path) -> tuple[dict[str, float], dict[str, int]]:
    """Per side, the mean over runs of the reception in the phase whose configuration is on that side."""
    runs = pd.read_csv(runs_csv)
    values: dict[str, list[float]] = {"far": [], "near": []}
    for phase in ("class1", "class2"):
        for side, reception in zip(runs[f"{phase}_side"], runs[f"reception_{phase}"], strict=True):
            if not math.isnan(reception):
                values[side].append(float(reception))
    return ({side: float(np.mean(v)) if v else math.nan for side, v in values.items()},
            {side: len(v) for side, v in values.items()})


def next_candidate(ev: Evaluation, targets: dict[str, float], shadowing_db: float, phy_spread_db: float
                   ) -> Candidate:
    """The probit update: each side's margin a_side from its measured z, then the candidate that puts
    both sides at their targets."""
    sigma = math.sqrt(shadowing_db**2 + ev.candidate.fading_sigma_db**2 + phy_spread_db**2)
    margins = {side: probit(ev.reception[side]) * sigma - ev.candidate.rx_gain_db for side in targets}
    return solve(margins, targets, shadowing_db, phy_spread_db)


def secant_candidate(history: list[Evaluation], targets: dict[str, float]) -> Candidate | None:
    """From the last three evaluations, an affine model of each side's z = Phi^-1(reception) in (gain,
    fading), solved for the targets (a secant step); None if the three are degenerate. The step is bounded
    (3 dB of gain, fading kept within 0-15 dB) so one noisy evaluation cannot throw it far."""
    last = history[-3:]
    if len(last) < 3:
        return None
    c = np.array([[e.candidate.rx_gain_db, e.candidate.fading_sigma_db] for e in last])
    z = np.array([[probit(e.reception[s]) for s in ("far", "near")] for e in last])
    dc, dz = (c[1:] - c[0]).T, (z[1:] - z[0]).T
    if abs(np.linalg.det(dc)) < 1e-9:
        return None
    jacobian = dz @ np.linalg.inv(dc)
    if abs(np.linalg.det(jacobian)) < 1e-9:
        return None
    best = min(range(3), key=lambda i: last[i].worst(targets))
    zt = np.array([_NORMAL.inv_cdf(targets[s]) for s in ("far", "near")])
    step = np.linalg.solve(jacobian, zt - z[best])
    step[0] = float(np.clip(step[0], -3.0, 3.0))
    gain, fading = c[best] + step
    return Candidate(float(gain), float(np.clip(fading, 0.0, 15.0)))


def solve(margins_db: dict[str, float], targets: dict[str, float], shadowing_db: float, phy_spread_db: float
          ) -> Candidate:
    """The gain and fading that put sides with median margins ``margins_db`` (at 0 dB gain) at ``targets``."""
    zt = {side: _NORMAL.inv_cdf(targets[side]) for side in targets}
    spread = margins_db["near"] - margins_db["far"]
    if spread <= 0 or zt["near"] <= zt["far"]:
        raise ValueError("the near side does not receive more than the far side: the model cannot separate them")
    floor = math.sqrt(shadowing_db**2 + phy_spread_db**2)
    sigma = max(spread / (zt["near"] - zt["far"]), floor)
    gain = sum(zt[side] * sigma - margins_db[side] for side in targets) / len(targets)
    return Candidate(gain, math.sqrt(max(sigma**2 - floor**2, 0.0)))


def first_candidate(anchors_m: dict[str, tuple[float, float]], basestation_m: tuple[float, float, float],
                    antenna_m: float, tx_dbm: float, threshold_dbm: float, targets: dict[str, float],
                    shadowing_db: float, phy_spread_db: float) -> Candidate:
    """From the median path loss to each configuration's anchor: a starting point, not a result."""
    bx, by, bz = basestation_m
    margins = {}
    for side, (x, y) in anchors_m.items():
        d = math.sqrt((x - bx) ** 2 + (y - by) ** 2 + (bz - antenna_m) ** 2)
        margins[side] = tx_dbm - float(phy.path_loss_db(d)) - threshold_dbm
    return solve(margins, targets, shadowing_db, phy_spread_db)


def calibrate(evaluate: Callable[[Candidate, int], Evaluation], targets: dict[str, float] = TARGETS,
              tolerance: float = 0.01, iterations: int = 6, start: Candidate | None = None,
              payload_bytes: int = 20, log: Callable[[str], None] = print) -> tuple[Evaluation, list[Evaluation]]:
    """Evaluate candidates until both sides are within ``tolerance`` of their targets (or ``iterations``
    evaluations); returns the best evaluation (smallest largest residual) and all of them."""
    base = profile_config("generic")
    psdu = phy.psdu_bytes(payload_bytes)
    threshold, spread = phy_threshold(base.noise_figure_db, psdu)
    lamp = LampParams(radio_profile="generic")  # the lamp's own geometry: anchors, basestation, antenna
    far, near = LAMP.anchors_m(lamp)
    candidate = start or first_candidate({"far": far, "near": near}, lamp.basestation_m, lamp.radio.antenna_height_m,
                                         lamp.radio.tx_power_dbm, threshold, targets, base.shadowing_sigma_db, spread)
    history: list[Evaluation] = []
    for k in range(iterations):
        ev = evaluate(candidate, k)
        history.append(ev)
        res = ev.residuals(targets)
        log(f"iteration {k}: rx_gain_db={candidate.rx_gain_db:.3f} fading_sigma_db={candidate.fading_sigma_db:.3f} "
            f"far={ev.reception['far']:.4f} near={ev.reception['near']:.4f} "
            f"residual_far={res['far']:+.4f} residual_near={res['near']:+.4f}")
        if ev.worst(targets) <= tolerance:
            break
        candidate = secant_candidate(history, targets) or next_candidate(ev, targets, base.shadowing_sigma_db,
                                                                         spread)
    best = min(history, key=lambda e: e.worst(targets))
    return best, history


def write_profiles(best: Evaluation, targets: dict[str, float], calibration: dict[str, object],
                   folder: Path = PROFILE_DIR) -> list[Path]:
    info = {**calibration, "targets": targets, "measured": {k: round(v, 6) for k, v in best.reception.items()},
            "residuals": {k: round(v, 6) for k, v in best.residuals(targets).items()},
            "runs_per_side": best.runs}
    written = []
    for name, reciprocal in (("epuck_board", False), ("epuck_board_reciprocal", True)):
        path = folder / f"{name}.toml"
        atomic_write(path, profile_text(best.candidate, reciprocal, info).encode())
        written.append(path)
    return written
