"""The study's figures (matplotlib, PNG), drawn like the paper's with the confidence bands it lacked.

fig2 passing success rate, fig3 scoring rate, fig4 expected reward (block averages of 50 episodes,
ensemble mean over trials, 95% t-band); fig5 one trial's weight trajectories per agent and
experiment; fig6 the Exp 4 master-servant relation (where the receiver runs and where the kicker
passes, and how often they agree); cells.png, per experiment, where the kicker and the receiver aim
(their chosen cells) in the first and the last :data:`CELLS_WINDOW` episodes, on the pitch.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from services.learning.cells import CELL_BOUNDS, N_CELLS  # noqa: E402
from services.study.analysis import BLOCK, Trial, block_means, ensemble_curve, window  # noqa: E402

CELLS_WINDOW = 200   # episodes of cells.png's first and last windows
COLORS = {1: "tab:blue", 2: "tab:orange", 3: "tab:green", 4: "tab:red"}
METRICS = {
    "fig2": ("passed", "passing success rate", (0, 1)),
    "fig3": ("scored", "scoring rate", (0, 1)),
    "fig4": ("reward", "expected reward", None),
}


def _curve_figure(data: dict[int, list[Trial]], metric: str, label: str, ylim, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    for exp, trials in sorted(data.items()):
        c = ensemble_curve(trials, metric)
        ax.plot(c.x, c.mean, color=COLORS.get(exp), label=f"Exp {exp} ({len(trials)} trials)")
        ax.fill_between(c.x, c.low, c.high, color=COLORS.get(exp), alpha=0.18, linewidth=0)
    ax.set_xlabel(f"episode (blocks of {BLOCK})")
    ax.set_ylabel(label)
    if ylim:
        ax.set_ylim(*ylim)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{label}: ensemble mean, 95% band over trials")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def weight_figure(data: dict[int, list[Trial]], path: Path, trial_index: int = 0) -> None:
    exps = sorted(data)
    fig, axes = plt.subplots(len(exps), 2, figsize=(9, 2.4 * len(exps) + 0.6), dpi=110, squeeze=False,
                             sharex=True)
    for row, exp in enumerate(exps):
        tr = data[exp][min(trial_index, len(data[exp]) - 1)]
        for col, role in enumerate(("kicker", "receiver")):
            ax = axes[row][col]
            w = tr.weights[role]
            for j in range(5):
                if np.isfinite(w[:, j]).any():
                    ax.plot(tr.episode, w[:, j], label=f"w{j + 1}", linewidth=1.2)
            ax.set_title(f"Exp {exp}, {role} (trial {tr.trial})", fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, ncol=5, loc="upper left")
            if row == len(exps) - 1:
                ax.set_xlabel("episode")
    fig.suptitle("Weight trajectories (one trial per experiment)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _cell_counts(cells: np.ndarray) -> np.ndarray:
    counts = np.zeros(N_CELLS)
    for c in cells[np.isfinite(cells)].astype(int):
        if 0 <= c < len(counts):
            counts[c] += 1
    return counts / max(1, counts.sum())


def _draw_cells(ax, freq: np.ndarray, title: str, cmap: str) -> None:
    from matplotlib.patches import Rectangle

    vmax = max(freq.max(), 1e-9)
    cm = plt.get_cmap(cmap)
    for k, (x0, x1, y0, y1) in enumerate(CELL_BOUNDS):
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=cm(freq[k] / vmax),
                               edgecolor="grey", linewidth=0.5))
        if freq[k] >= 0.03:
            ax.text((x0 + x1) / 2, (y0 + y1) / 2, f"{100 * freq[k]:.0f}", ha="center", va="center", fontsize=6)
    ax.axvline(52.5, color="k", linewidth=1)
    ax.set_xlim(31, 59)
    ax.set_ylim(-21, 21)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)")


def _draw_pitch_end(ax) -> None:
    """The attacking end of the pitch (rcssserver sizes): goal line, penalty and goal areas, goal."""
    from matplotlib.patches import Rectangle

    for x0, half_w, depth in ((52.5 - 16.5, 40.32 / 2, 16.5), (52.5 - 5.5, 18.32 / 2, 5.5), (52.5, 14.02 / 2, 2.44)):
        ax.add_patch(Rectangle((x0, -half_w), depth, 2 * half_w, fill=False, edgecolor="k", linewidth=0.9, zorder=3))
    ax.plot([52.5, 52.5], [-21, 21], color="k", linewidth=1.2, zorder=3)
    ax.plot(52.5 - 11.0, 0.0, "k.", markersize=3, zorder=3)


def chosen_cells(trials: list[Trial], role: str, window_n: int = CELLS_WINDOW) -> list[tuple[str, np.ndarray]]:
    """The role's chosen-cell frequencies (35, summing to 1) in the first and the last ``window_n``
    episodes of the trials (pooled; the windows overlap when a trial is shorter than 2 x window_n),
    each with its label."""
    n = min(t.n for t in trials)
    w = min(window_n, n)
    out = []
    for sl, label in ((slice(0, w), f"episodes 1-{w}"), (slice(n - w, n), f"episodes {n - w + 1}-{n}")):
        out.append((label, _cell_counts(np.concatenate([getattr(t, f"{role}_cell")[sl] for t in trials]))))
    return out


def cells_figure(data: dict[int, list[Trial]], path: Path, window_n: int = CELLS_WINDOW) -> None:
    """cells.png: per experiment (a row), heat maps of the kicker's and the receiver's chosen cells in
    the first and the last ``window_n`` episodes of every trial (pooled over the trials), on the pitch."""
    exps = sorted(data)
    fig, axes = plt.subplots(len(exps), 4, figsize=(11, 4.3 * len(exps) + 0.5), dpi=100, squeeze=False)
    for row, exp in enumerate(exps):
        col = 0
        for role, cmap in (("kicker", "Reds"), ("receiver", "Blues")):
            for label, freq in chosen_cells(data[exp], role, window_n):
                ax = axes[row][col]
                _draw_cells(ax, freq, f"Exp {exp}, {role}: {label}", cmap)
                _draw_pitch_end(ax)
                col += 1
        axes[row][0].set_ylabel(f"Exp {exp}: y (m)")
    fig.suptitle(f"Where the learners aim: chosen cells (% of episodes, pooled over trials), first and last "
                 f"{window_n} episodes")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def master_servant_figure(trials: list[Trial], path: Path) -> None:
    """Exp 4: where the receiver runs vs where the kicker passes (last quarter), and agreement over time."""
    late = [slice(window(t.n, "end").start, t.n) for t in trials]
    rc = np.concatenate([t.receiver_cell[s] for t, s in zip(trials, late, strict=True)])
    kc = np.concatenate([t.kicker_cell[s] for t, s in zip(trials, late, strict=True)])
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4), dpi=110)
    _draw_cells(axes[0], _cell_counts(rc), "receiver's target cell (% of late episodes)", "Blues")
    _draw_cells(axes[1], _cell_counts(kc), "kicker's target cell (% of late episodes)", "Reds")
    axes[0].set_ylabel("y (m)")
    ax = axes[2]
    agree = [block_means((t.kicker_cell == t.receiver_cell).astype(float)) for t in trials]
    nb = min(len(a) for a in agree)
    mat = np.vstack([a[:nb] for a in agree])
    x = (np.arange(nb) + 1) * BLOCK
    ax.plot(x, mat.mean(axis=0), color="tab:purple", label="a_K == a_R")
    if "receiver_start_cell" in trials[0].extra:
        stay = [block_means((t.receiver_cell == t.extra["receiver_start_cell"]).astype(float)) for t in trials]
        ax.plot(x, np.vstack([s[:nb] for s in stay]).mean(axis=0), color="tab:blue",
                label="receiver stays in its own cell")
    ax.set_ylim(0, 1)
    ax.set_xlabel("episode")
    ax.set_ylabel("rate (ensemble mean)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Exp 4: servant kicker follows the master receiver", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def draw_all(data: dict[int, list[Trial]], out: Path) -> list[Path]:
    """Write fig2.png .. fig6.png into ``out``; returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (metric, label, ylim) in METRICS.items():
        p = out / f"{name}.png"
        _curve_figure(data, metric, label, ylim, p)
        paths.append(p)
    p = out / "fig5.png"
    weight_figure(data, p)
    paths.append(p)
    p = out / "fig6.png"
    exp4 = data.get(4) or data[max(data)]
    master_servant_figure(exp4, p)
    paths.append(p)
    return paths
