"""Plots of a study (matplotlib, PNG, atomic writes).

* ``vs_<axis>.png``: each response against a numeric parameter axis, one colour per record
  (and scale factor); when other axes vary too, one line per combination of their values
  (text axes such as fps_model change the line style).
* ``exceedance.png``: empirical exceedance curves P(response > x) = (number of cases
  above x)/(number of cases), per record and over all cases.
"""
from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

from drakeiso.io.atomic import atomic_path
from drakeiso.study.run import RESPONSES


def _responses(rows):
    return [(k, lab) for k, lab in RESPONSES
            if any(isinstance(r.get(k), (int, float)) and math.isfinite(r[k]) for r in rows)]


def _exceedance(values):
    """Step curve (x, P(X > x)) of the empirical distribution, starting at P = 1."""
    v = np.sort(values)
    return np.r_[v[0], v], np.r_[1.0, 1.0 - np.arange(1, len(v) + 1) / len(v)]


def _save(fig, path: Path):
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)


def plot_study(plan, rows, out: Path) -> list:
    """Write the study's PNGs into ``out``; returns their paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "ok"]
    resp = _responses(ok)
    if not ok or not resp:
        return []
    written = []
    motions = list(dict.fromkeys((r["record"], r["scale"]) for r in ok))
    colours = {m: plt.cm.tab10(i % 10) for i, m in enumerate(motions)}
    styles = itertools.cycle(["-", "--", ":", "-."])
    numeric = [a for a in plan.axes if a.kind != "text"]
    text = [a for a in plan.axes if a.kind == "text"]
    style_of = {}
    for combo in itertools.product(*[a.values for a in text]):
        style_of[combo] = next(styles)
    for a in numeric:
        others = [b.name for b in plan.axes if b is not a]
        fig, axes = plt.subplots(len(resp), 1, figsize=(7, 2.4 * len(resp) + 0.6), sharex=True, squeeze=False)
        for m in motions:
            sel = [r for r in ok if (r["record"], r["scale"]) == m]
            groups = {}
            for r in sel:
                groups.setdefault(tuple(r[o] for o in others), []).append(r)
            for gi, (g, rs) in enumerate(groups.items()):
                rs.sort(key=lambda r: r[a.name])
                x = [r[a.name] for r in rs]
                ls = style_of.get(tuple(r_ for r_ in (rs[0][t.name] for t in text)), "-")
                label = f"{m[0]} ×{m[1]:g}" if gi == 0 else None
                for i, (k, _) in enumerate(resp):
                    axes[i, 0].plot(x, [r[k] for r in rs], ls, marker="o", ms=3, lw=0.9, color=colours[m],
                                    alpha=0.85 if len(groups) < 8 else 0.4, label=label)
        for i, (k, lab) in enumerate(resp):
            axes[i, 0].set_ylabel(lab, fontsize=8)
            axes[i, 0].grid(alpha=0.3)
        if a.log:
            axes[-1, 0].set_xscale("log")
        axes[-1, 0].set_xlabel(f"{a.name}  ({', '.join(a.paths[:2])}{' ...' if len(a.paths) > 2 else ''})",
                               fontsize=8)
        axes[0, 0].legend(fontsize=7, loc="best")
        title = f"response vs {a.name}, per record"
        if text:
            title += "; line style " + ", ".join(f"{'/'.join(map(str, c))}: '{st}'" for c, st in style_of.items())
        fig.suptitle(title, fontsize=9)
        fig.tight_layout()
        written.append(out / f"vs_{a.name}.png")
        _save(fig, written[-1])
        plt.close(fig)

    fig, axes = plt.subplots(1, len(resp), figsize=(3.6 * len(resp), 3.4), squeeze=False)
    for i, (k, lab) in enumerate(resp):
        ax = axes[0, i]
        for m in motions:
            ax.step(*_exceedance([r[k] for r in ok if (r["record"], r["scale"]) == m]), where="post",
                    color=colours[m], lw=1.0, label=f"{m[0]} ×{m[1]:g}")
        if len(motions) > 1:
            ax.step(*_exceedance([r[k] for r in ok]), where="post", color="k", lw=1.8, label="all")
        ax.set_xlabel(lab, fontsize=8)
        ax.set_ylabel("P(exceedance)", fontsize=8)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"exceedance over {len(ok)} cases", fontsize=9)
    fig.tight_layout()
    written.append(out / "exceedance.png")
    _save(fig, written[-1])
    plt.close(fig)
    return written
