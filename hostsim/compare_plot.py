"""The paper's Figures 9-12 for our system, from a comparison (hostsim/compare.py), as PNG.

    fig09_rod_lengths.png     rod lengths, plant (solid) and reference (dashed)
    fig10_rod_forces.png      rod forces at the straps (load-cell truth), compression +
    fig11_tracking_errors.png tracking errors of the four rods, PD baseline above, the
                              tracker with mean deviation coupling below (same scale)
    fig12_sync_error.png      rod 1 vs rod 2 synchronisation error e1 - e2, every
                              strategy on one axis
Figures 9 and 10 show the paper's proposal (the tracker with mean deviation coupling).
Every title names the scenario, plant and seed (the comparison's first); the push
disturbance is shaded. Units: s, mm, N. matplotlib is imported only here.
"""

import os
import re

import numpy as np

from hostsim.compare import BASELINE
from hostsim.plot import ROD_COLOURS

PROPOSAL = "mean_deviation_coupling"
STRATEGY_STYLE = {
    BASELINE: ("black", ":"),
    "parallel": ("tab:gray", "-"),
    "master_slave": ("tab:orange", "-"),
    "relative_coupling": ("tab:green", "-"),
    "deviation_coupling": ("tab:purple", "-"),
    "mean_deviation_coupling": ("tab:red", "-"),
}
_PUSH = re.compile(r"push:(\d)@(\d+)ms\+(\d+)ms:([0-9.]+)N")


def _push_window(spec):
    """(rod, start s, end s, force N) of the comparison's push, or None."""
    m = _PUSH.fullmatch(spec or "")
    if m is None:
        return None
    start = int(m.group(2)) * 1e-3
    return int(m.group(1)), start, start + int(m.group(3)) * 1e-3, float(m.group(4))


def plot_comparison(result, out_dir: str) -> list[str]:
    """Write the four figures into out_dir (made if missing); returns their paths."""
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    seed = result.seeds[0]
    where = "scenario %s, %s plant, LuGre friction drifting, seed %d" % (
        result.scenario,
        result.plant,
        seed,
    )
    push = _push_window(result.disturbance)
    proposal = result.runs[PROPOSAL][0]
    tr = proposal.traces
    t = tr["time_s"]
    paths = []

    def save(fig, name):
        path = os.path.join(out_dir, name)
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)

    def shade(ax):
        if push is not None:
            rod, t0, t1, force = push
            ax.axvspan(
                t0,
                t1,
                color="gold",
                alpha=0.25,
                lw=0,
                label="push %g N on rod %d"
                % (
                    force,
                    rod,
                ),
            )

    fig, ax = plt.subplots(figsize=(12, 6), layout="constrained")
    for rod in range(4):
        c = ROD_COLOURS[rod]
        ax.plot(t, tr["true_mm"][:, rod], color=c, lw=1.2, label="rod %d" % (rod + 1))
        ax.plot(t, tr["ref_mm"][:, rod], color=c, lw=1.0, ls="--")
    ax.plot([], [], color="gray", ls="--", label="reference")
    shade(ax)
    _finish(ax, "rod length [mm]", ncol=6)
    fig.suptitle("Fig 9 - rod lengths, %s: %s" % (proposal.tracker_name, where))
    save(fig, "fig09_rod_lengths.png")

    fig, ax = plt.subplots(figsize=(12, 6), layout="constrained")
    for rod in range(4):
        label = "rod %d" % (rod + 1)
        ax.plot(t, tr["force_N"][:, rod], color=ROD_COLOURS[rod], lw=1.0, label=label)
    ax.axhline(0.0, color="black", lw=0.5)
    shade(ax)
    _finish(ax, "rod force [N], compression +", ncol=5)
    fig.suptitle("Fig 10 - rod forces at the straps, %s: %s" % (proposal.tracker_name, where))
    save(fig, "fig10_rod_forces.png")

    # each panel on its own scale: the baseline's errors are tens of times the proposal's
    fig, axes = plt.subplots(2, 1, figsize=(12, 8), sharex=True, layout="constrained")
    for ax, name in zip(axes, (BASELINE, PROPOSAL), strict=True):
        run = result.runs[name][0]
        err = run.traces["error_mm"]
        for rod in range(4):
            e = err[:, rod]
            ok = np.isfinite(e)
            label = "rod %d  rms %.4f, max %.4f mm" % (
                rod + 1,
                np.sqrt(np.mean(e[ok] ** 2)),
                np.max(np.abs(e[ok])),
            )
            ax.plot(run.traces["time_s"], e, color=ROD_COLOURS[rod], lw=0.8, label=label)
        ax.axhline(0.0, color="black", lw=0.5)
        shade(ax)
        ax.set_title(run.tracker_name + (" (PD baseline)" if name == BASELINE else ""))
        _finish(ax, "tracking error [mm]", ncol=3, xlabel=ax is axes[-1])
    fig.suptitle("Fig 11 - tracking errors (reference - plant): %s" % where)
    save(fig, "fig11_tracking_errors.png")

    # top: every combination on one axis, as the paper's Fig 12; bottom: the tracker's
    # strategies alone, on the scale their differences need
    fig, axes = plt.subplots(2, 1, figsize=(12, 9), sharex=True, layout="constrained")
    for ax, with_baseline in zip(axes, (True, False), strict=True):
        for name, runs in result.runs.items():
            if name in result.same_run:
                continue  # the same run as another entry: one curve
            if name == BASELINE and not with_baseline:
                continue
            run = runs[0]
            e = run.traces["error_mm"]
            s12 = e[:, 0] - e[:, 1]
            ok = np.isfinite(s12)
            colour, style = STRATEGY_STYLE[name]
            who = run.tracker_name
            if name == BASELINE:
                who = "pd baseline (pd, parallel)"
            elif "+" not in who:
                who += "+parallel"
            label = "%s  rms %.4f mm" % (who, np.sqrt(np.mean(s12[ok] ** 2)))
            lw = 1.4 if name == PROPOSAL else 0.9
            ax.plot(run.traces["time_s"], s12, color=colour, ls=style, lw=lw, label=label)
        ax.axhline(0.0, color="black", lw=0.5)
        shade(ax)
        ax.set_title("every combination" if with_baseline else "the tracker's strategies alone")
        _finish(ax, "sync error e1 - e2 [mm]", ncol=3, xlabel=ax is axes[-1])
    fig.suptitle("Fig 12 - rod 1 vs rod 2 synchronisation error (on tracking errors): %s" % where)
    save(fig, "fig12_sync_error.png")
    return paths


def _finish(ax, ylabel, ncol, xlabel=True):
    if xlabel:
        ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.3, alpha=0.6)
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.3 * (hi - lo))  # room for the legend above the curves
    ax.legend(loc="upper center", fontsize=8, ncol=ncol, framealpha=0.9)
