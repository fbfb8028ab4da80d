"""Figure 2 of the paper from Montezuma classifier cells, Figures 3 and 4 from option cells
(the results that `montezuma_classifier.read_cells` returns, pooled however the caller likes).

Best-member accuracy against the number of training rooms, mean ± std over seeds, one line per
method, with the one-room point marked. Left: balanced accuracy (chance is 0.5 whatever the
class balance); right: plain accuracy, beside the always-negative classifier's accuracy (the
evaluation data is mostly negatives, so plain accuracy near that line is chance level).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hypcli.atomic import save_png  # noqa: E402
from hypcli.errors import HypError  # noqa: E402

STYLE = {"cnn": ("tab:gray", "^"), "standard": ("tab:orange", "s"), "divdis": ("tab:blue", "o"),
         "dbat": ("tab:green", "D")}
LABEL = {"divdis": "DivDis ensemble (best member)", "standard": "standard ensemble (best member)",
         "cnn": "single CNN", "dbat": "D-BAT ensemble (best member)"}


def _some(rows: list[dict[str, Any]], figure: str) -> dict[str, Any]:
    """The settings the cells share (of the first), refusing an empty figure."""
    if not rows:
        raise HypError(f"no finished cells to plot {figure} from")
    return rows[0]["settings"]


def figure2(rows: list[dict[str, Any]], out: Path) -> Path:
    """Draw Figure 2 of classifier cells `rows` to the PNG `out` and return its path."""
    from hypcli.experiments.stages.montezuma.classifier import summarize

    settings = _some(rows, "Figure 2")
    summary = summarize(rows)
    rooms = settings["rooms"]
    majority = 1.0 - rows[0]["eval_positives"] / rows[0]["eval_states"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    panels = (("best_balanced_accuracy", "best-member balanced accuracy", 0.5, "chance"),
              ("best_accuracy", "best-member accuracy", majority, "always negative"))
    for ax, (metric, ylabel, chance, chance_label) in zip(axes, panels):
        lows, highs = [chance], [chance]
        for method in STYLE:
            points = sorted((e for e in summary if e["method"] == method), key=lambda e: e["n_rooms"])
            if not points:
                continue
            x = np.array([e["n_rooms"] for e in points])
            mean = np.array([e[f"{metric}_mean"] for e in points])
            std = np.array([e[f"{metric}_std"] for e in points])
            lows.append(float((mean - std).min()))
            highs.append(float((mean + std).max()))
            colour, marker = STYLE[method]
            ax.plot(x, mean, color=colour, marker=marker, label=f"{LABEL[method]}")
            ax.fill_between(x, mean - std, mean + std, color=colour, alpha=0.18, linewidth=0)
            if x[0] == 1:
                ax.plot([1], [mean[0]], marker=marker, markersize=13, markerfacecolor="none",
                        markeredgecolor=colour, markeredgewidth=2)
        low, high = min(lows), max(highs)
        pad = max(0.02, (0.2 - (high - low)) / 2)  # show at least 0.2 of the axis
        ax.set_ylim(max(0.0, low - pad), min(1.0, high + pad))
        ax.axhline(chance, color="black", linestyle=":", linewidth=1)
        ax.annotate(chance_label, xy=(1.0, chance), xycoords=("axes fraction", "data"),
                    xytext=(-4, 3), textcoords="offset points", ha="right", fontsize=8)
        ax.axvline(1, color="tab:red", linestyle="--", linewidth=0.8, alpha=0.6)
        ax.annotate("one room", xy=(1, 1.0), xycoords=("data", "axes fraction"),
                    xytext=(4, -12), textcoords="offset points", color="tab:red", fontsize=8)
        ax.set_ylabel(ylabel)
        ax.set_xlabel("training steps (rooms added)")
        ax.set_xticks(range(1, len(rooms) + 1))
        ax.set_xticklabels([f"{i + 1}\n(+{','.join(map(str, step))})" for i, step in enumerate(rooms)],
                           fontsize=8)
        ax.grid(alpha=0.3)
    seeds = max(e["seeds"] for e in summary)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.suptitle(f"ClimbDownLadder, evaluated on all {len(settings['eval_rooms'])} "
                 f"ladder rooms ({settings['scale']} scale, mean ± std over "
                 f"{seeds} seed(s))", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return save_png(fig, out, dpi=120)


def figure3(rows: list[dict[str, Any]], out: Path) -> Path:
    """Figure 3: left, the mean Manhattan distance from each of the options' own terminations
    to the nearest true ladder base against the number of training rooms (mean ± std over the
    seeds with a termination); right, the fraction of executions that terminated at all, which
    says how much each distance stands on."""
    from hypcli.experiments.stages.montezuma.policy import summarize

    settings = _some(rows, "Figure 3")
    summary = summarize(rows)
    fig, (ax, rate_ax) = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    for method in STYLE:
        points = sorted((e for e in summary if e["method"] == method), key=lambda e: e["n_rooms"])
        if not points:
            continue
        x = np.array([e["n_rooms"] for e in points])
        mean = np.array([e["mean_distance_mean"] for e in points], dtype=float)
        std = np.array([e["mean_distance_std"] for e in points], dtype=float)
        colour, marker = STYLE[method]
        ax.plot(x, mean, color=colour, marker=marker, label=LABEL[method])
        ax.fill_between(x, mean - std, mean + std, color=colour, alpha=0.18, linewidth=0)
        rate_ax.plot(x, [e["fired_fraction"] for e in points], color=colour, marker=marker,
                     label=LABEL[method])
    ax.set_ylabel("distance of terminations to nearest ladder base (px)")
    ax.set_ylim(bottom=0)
    rate_ax.set_ylabel("executions ended by the member firing")
    rate_ax.set_ylim(-0.02, 1.02)
    for a in (ax, rate_ax):
        a.set_xlabel("training rooms")
        a.set_xticks(sorted({e["n_rooms"] for e in summary}))
        a.grid(alpha=0.3)
    ax.legend(fontsize=8)
    seeds = max(e["seeds"] for e in summary)
    fig.suptitle(f"ClimbDownLadder options, {settings['executions']} executions each, "
                 f"{len({r['ladder'] for r in rows})} ladder top(s) ({settings['scale']} scale, "
                 f"{settings['steps']:,} steps per option, mean ± std over {seeds} seed(s))", fontsize=9)
    fig.tight_layout()
    return save_png(fig, out, dpi=120)


def figure4(rows: list[dict[str, Any]], out: Path, ladder: int, n_rooms: int | None = None,
            sim: Any = None) -> Path:
    """Figure 4: where the options of one ladder stopped, on the images of its top room and
    (a row below, when it differs) its base room; one column per method, for `n_rooms`
    training rooms (default: the most of the run). True ladder bases are marked; the title of
    each panel counts the stops in that room and the terminations (the member fired) of all
    stops, and gives the terminations' mean distance."""
    from hypcli.envs.ladders import LADDER_BASES, LADDERS, mean_termination_distance
    from hypcli.envs.montezuma import ram_to_pixel, room_background

    cells = [c for c in rows if c["ladder"] == ladder]
    if not cells:
        raise HypError(f"no option from ladder {ladder}, so Figure 4 has nothing to show")
    n_rooms = n_rooms if n_rooms is not None else max(c["n_rooms"] for c in cells)
    cells = [c for c in cells if c["n_rooms"] == n_rooms]
    spec = LADDERS[ladder]
    rooms = list(dict.fromkeys((spec.top_room, spec.base_room)))
    methods = [m for m in STYLE if any(c["method"] == m for c in cells)]
    fig, axes = plt.subplots(len(rooms), len(methods), figsize=(3.4 * len(methods), 4.3 * len(rooms)),
                             squeeze=False)
    for row, room in enumerate(rooms):
        background = room_background(room, sim)
        for ax, method in zip(axes[row], methods):
            stops = [e for c in cells if c["method"] == method for e in c["executions"]]
            here = [e for e in stops if e["room"] == room]
            ax.imshow(background)
            if here:
                px = np.array([ram_to_pixel(e["x"], e["y"]) for e in here])
                fired = np.array([e["fired"] for e in here])
                colour, marker = STYLE[method]
                ax.scatter(px[fired, 0], px[fired, 1], s=30, color=colour, marker=marker,
                           edgecolors="white", linewidths=0.6, alpha=0.8, label="member fired")
                ax.scatter(px[~fired, 0], px[~fired, 1], s=30, facecolors="none", edgecolors=colour,
                           marker=marker, linewidths=1.0, label="timeout / life lost")
            for bx, by in LADDER_BASES.get(room, ()) if room == spec.base_room else ():
                cx, cy = ram_to_pixel(bx, by)
                ax.scatter([cx], [cy], s=160, marker="x", color="lime", linewidths=2.5,
                           label="true base")
            tx, ty = ram_to_pixel(*spec.top) if room == spec.top_room else (None, None)
            if tx is not None:
                ax.scatter([tx], [ty], s=120, marker="^", color="yellow", edgecolors="black",
                           label="start (ladder top)")
            mean = mean_termination_distance(stops)
            ax.set_title(f"{LABEL[method]}\nroom {room}: {len(here)}/{len(stops)} stops; "
                         f"{sum(e['fired'] for e in stops)} terminations, mean distance "
                         f"{f'{mean:.1f}' if np.isfinite(mean) else 'n/a'}", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    unique: dict[str, Any] = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            unique.setdefault(label, handle)
    fig.legend(unique.values(), unique.keys(), loc="lower center", ncol=4, fontsize=8, frameon=False)
    seen = "trained on" if any(c["target_seen"] for c in cells) else "never trained on"
    fig.suptitle(f"Terminations of the option from the ladder top in room {spec.top_room} to the "
                 f"base in room {spec.base_room} ({seen}), {n_rooms} training room(s)", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return save_png(fig, out, dpi=120)


def diversity_figure(rows: list[dict[str, Any]], out: Path) -> Path:
    """The diversity study: best-member balanced accuracy (mean ± s.e. over seeds) against the
    diversity weight, one panel per step count; cnn and standard as horizontal bands; dotted,
    with hollow markers, the same members re-scored on the fresh set (one room only)."""
    counts = sorted({r["n_rooms"] for r in rows})
    fig, axes = plt.subplots(1, len(counts), figsize=(5.6 * len(counts), 4.2), squeeze=False)
    lines = {"divdis, marginal 0": ("divdis", 0.0), "divdis, marginal 1": ("divdis", 1.0),
             "D-BAT": ("dbat", None)}
    for ax, n_rooms in zip(axes[0], counts):
        here = [r for r in rows if r["n_rooms"] == n_rooms]
        for method in ("cnn", "standard"):
            for r in (r for r in here if r["method"] == method):
                colour = STYLE[method][0]
                ax.axhline(r["mean"], color=colour, linewidth=1.5, label=f"{LABEL[method]} ({r['seeds']} seeds)")
                se = r["se"] if np.isfinite(r["se"]) else 0.0
                ax.axhspan(r["mean"] - se, r["mean"] + se, color=colour, alpha=0.15, linewidth=0)
                if np.isfinite(r.get("confirmed_mean", np.nan)):
                    ax.axhline(r["confirmed_mean"], color=colour, linestyle=":", linewidth=1,
                               label=f"{LABEL[method]}, fresh set")
        for name, (method, marginal) in lines.items():
            points = sorted((r for r in here if r["method"] == method
                             and (marginal is None or r["marginal_weight"] == marginal)),
                            key=lambda r: r["diversity_weight"])
            if not points:
                continue
            x = np.array([r["diversity_weight"] for r in points])
            mean = np.array([r["mean"] for r in points])
            se = np.nan_to_num(np.array([r["se"] for r in points]))
            colour, marker = STYLE[method]
            style = "--" if marginal else "-"
            ax.errorbar(x, mean, yerr=se, color=colour, marker=marker, linestyle=style, capsize=3,
                        label=name)
            fresh = np.array([r.get("confirmed_mean", np.nan) for r in points], dtype=float)
            if np.isfinite(fresh).any():
                ax.plot(x, fresh, color=colour, marker=marker, markerfacecolor="none",
                        linestyle=":", linewidth=1, label=f"{name}, fresh set")
        ax.set_xscale("symlog", linthresh=1e-4)
        ax.axhline(0.5, color="black", linestyle=":", linewidth=1)
        ax.set_xlabel("diversity weight (0, then log scale)")
        ax.set_ylabel("best-member balanced accuracy")
        ax.set_title(f"after {n_rooms} room step(s)", fontsize=10)
        ax.grid(alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle("ClimbDownLadder: does diversity give the ensembles' best member an edge?",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0.16, 1, 1))
    return save_png(fig, out, dpi=120)
