"""``diagnosis.json``, ``report.md`` and the figures it references (written atomically)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from drakeiso.diagnose import outcome as _outcome
from drakeiso.io.atomic import atomic_path, atomic_write_json, atomic_write_text


def _fig(path: Path, fig):
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def _plots(diag, out: Path) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import scipy.signal

    figs = {}
    fb, base = diag.fits["baseline"]
    ff, final = diag.fits["final"]
    res = fb.res
    fs = fb.problem.dataset.tests[0].sample_rate_hz
    for k in res.tests:
        chans = res.channels[k]
        t = np.arange(len(res.meas[k])) / fs
        yb = res.oriented(base.predictions, fb._angles(base.rung.values))[k]
        yf = ff.res.oriented(final.predictions, ff._angles(final.rung.values))[k]
        fig, axes = plt.subplots(len(chans), 2, figsize=(12, 1.4 * len(chans) + 1), sharex="col", squeeze=False)
        for i, c in enumerate(chans):
            m = res.meas[k][:, i] - res.meas[k][:, i].mean()
            axes[i, 0].plot(t, m, "k", lw=0.6, label="measured")
            axes[i, 0].plot(t, yb[: len(t), i] - yb[: len(t), i].mean(), "C1", lw=0.6, label="baseline")
            axes[i, 0].plot(t, yf[: len(t), i] - yf[: len(t), i].mean(), "C0", lw=0.6, ls="--", label="final")
            axes[i, 0].set_ylabel(c, rotation=0, labelpad=14)
            axes[i, 1].plot(t, base.residuals[k][:, i] * res.scale[k][i], "C1", lw=0.5, label="baseline residual")
            axes[i, 1].plot(t, final.residuals[k][:, i] * ff.res.scale[k][i], "C0", lw=0.5, label="final residual")
        axes[0, 0].legend(fontsize=7, loc="upper right")
        axes[0, 1].legend(fontsize=7, loc="upper right")
        axes[-1, 0].set_xlabel("time since release [s]")
        axes[-1, 1].set_xlabel("time since release [s]")
        fig.suptitle(f"{k}: accelerations [m/s²] and residuals (simulated − measured)")
        fig.tight_layout()
        name = f"fit_{k}.png"
        _fig(out / name, fig)
        plt.close(fig)
        figs[f"fit_{k}"] = name
    # residual spectra against the model's frequencies
    fig, ax = plt.subplots(figsize=(9, 4))
    for i, c in enumerate(res.channels[res.tests[0]]):
        r = np.concatenate([base.residuals[k][:, i] for k in res.tests if i < base.residuals[k].shape[1]])
        f, p = scipy.signal.welch(r, fs=fs, nperseg=min(len(r), int(4 * fs)))
        ax.semilogy(f, p, lw=0.7, label=c)
    fs1 = diag.features.get("superstructure_flexibility", {}).get("numbers", {}).get("f_s1_hz")
    if fs1:
        ax.axvline(fs1, color="k", ls=":", lw=0.8, label=f"1st fixed-base superstructure mode {fs1:.2f} Hz")
    fi = diag.features.get("residual", {}).get("dominant_frequency_hz")
    if fi:
        ax.axvline(fi, color="r", ls="--", lw=0.8, label=f"isolation {fi:.2f} Hz")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("baseline residual PSD [1/Hz] (normalised)")
    ax.legend(fontsize=6, ncol=3)
    fig.tight_layout()
    _fig(out / "residual_spectra.png", fig)
    plt.close(fig)
    figs["spectra"] = "residual_spectra.png"
    # evidence ranking of the first round
    if diag.rounds:
        rk = diag.rounds[0]["ranking"]
        fig, ax = plt.subplots(figsize=(7, 0.4 * len(rk) + 1))
        ax.barh([r["effect"] for r in rk][::-1], [r["score"] for r in rk][::-1], color="C2")
        ax.set_xlabel("evidence score (round 1)")
        fig.tight_layout()
        _fig(out / "evidence.png", fig)
        plt.close(fig)
        figs["evidence"] = "evidence.png"
    return figs


def _fmt_params(params: dict, units: dict) -> str:
    rows = ["| parameter | value | unit |", "| --- | --- | --- |"]
    for k, v in params.items():
        rows.append(f"| {k} | {v:.5g} | {units.get(k, '-')} |")
    return "\n".join(rows)


def write_report(diag, out_dir, title: str = "", plots: bool = True) -> Path:
    """Write DIR/diagnosis.json, DIR/report.md and the PNGs; returns the report path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "diagnosis.json", diag.to_dict())
    figs = _plots(diag, out) if plots else {}
    b, f = diag.baseline, diag.final
    acc = [x for x in diag.findings if x.accepted]
    acc.sort(key=lambda x: x.effect != diag.principal)  # the principal finding first
    L = [f"# Diagnosis{': ' + title if title else ''}", "", diag.answer, ""]
    res = f.get("residual") or {}
    documented = b.get("kind") == "documented"
    if acc and acc[0].kind == "removal":
        L.append(f"**Principal finding: `{acc[0].effect}`** — {acc[0].evidence}: with {acc[0].extension} the "
                 f"held-out NRMSE goes from {acc[0].nrmse_before:.4f} to {acc[0].nrmse_after:.4f} "
                 f"(gain {100 * acc[0].gain:+.1f} %), accepted by the removal rule.")
    elif acc:
        L.append(f"**Principal finding: `{acc[0].effect}`** — {acc[0].evidence}. Adding *{acc[0].extension}* "
                 f"lowers the held-out NRMSE from {acc[0].nrmse_before:.4f} to {acc[0].nrmse_after:.4f} "
                 f"(gain {100 * acc[0].gain:.1f} %).")
        if len(acc) > 1:
            L.append("")
            L.append("Further accepted findings: " + "; ".join(
                f"`{x.effect}` (gain {100 * x.gain:.1f} %)" for x in acc[1:]) + ".")
            shares = [x for x in acc if x.contribution is not None]
            if shares:
                L += ["", "Contributions to the final model (how much its residual power rises, in noise powers, "
                      "when the effect alone is left out, every other value as fitted; the largest is the "
                      "principal finding): " + "; ".join(f"`{x.effect}` {x.contribution:.0f}" for x in shares) + "."]
    elif f.get("explained", False):
        L.append("**No accepted finding (effect `none`)**: no extension of the baseline improves the fit of "
                 "held-out tests significantly against the noise level"
                 + (" and the data support every documented effect" if documented else "")
                 + "; the baseline explains the data.")
    else:
        L.append("**No accepted finding**: no extension of the baseline improves the fit of held-out tests "
                 "significantly against the noise level"
                 + (" and no documented effect is contradicted" if documented else "") + ".")
    if res and not res["explained"]:
        L += ["", f"**Outcome `unexplained`**: the final model does not explain the data: {res['text']}. "
              "The residual per channel is tabulated below."]
    kind = {"documented": "the model as documented, calibrated", "stripped": "the stripped model"}.get(b.get("kind"), "")
    L += ["", f"Baseline ({kind}): {b['model']} — NRMSE {b['nrmse']:.4f}" if kind else f"Baseline: {b['model']} — NRMSE {b['nrmse']:.4f}"
          + (f" (held out {b['held_out_nrmse']:.4f})" if b.get("held_out_nrmse") is not None else "") + ".",
          f"Final: {f['model']} — NRMSE {f['nrmse']:.4f}"
          + (f" (held out {f['held_out_nrmse']:.4f})" if f.get("held_out_nrmse") is not None else "") + ".",
          ""]
    held = _outcome.describe_bounds(f.get("at_bounds", []), f.get("param_units", {}))
    L += [held, ""] if held else []
    L += [f"{diag.simulations} simulations (Drake diagram, batched), {diag.wall_time_s:.0f} s.", ""]
    if res:
        L += ["Residual power over noise power (noise: MAD of each channel's second differences; "
              f"unexplained above {res['threshold']:.0f}×):", "",
              "| channel | baseline | final |", "| --- | --- | --- |"]
        rb = (b.get("residual") or {}).get("channel_ratio", {})
        for c, v in res["channel_ratio"].items():
            mark = " **unexplained**" if c in res["carriers"] else ""
            L.append(f"| {c} | {rb.get(c, float('nan')):.2f} | {v:.2f}{mark} |")
        L.append(f"| all | {b.get('excess_over_noise', float('nan')):.2f} | {f['excess_over_noise']:.2f} |")
        L.append("")
    L += ["## 1. What is wrong with the baseline", "",
          "NRMSE per channel (residual RMS / measured RMS) of the fitted baseline:", ""]
    tests = list(b["channel_nrmse"])
    chans = list(b["channel_nrmse"][tests[0]])
    L.append("| channel | " + " | ".join(tests) + " |")
    L.append("| --- |" + " --- |" * len(tests))
    for c in chans:
        L.append(f"| {c} | " + " | ".join(f"{b['channel_nrmse'][t].get(c, float('nan')):.3f}" for t in tests) + " |")
    L.append("")
    w = diag.features.get("residual", {}).get("whiteness", {})
    if w:
        L.append(f"The residual's excess over the estimated noise is {w['excess_over_noise']:.2f} times the noise "
                 f"power; its lag-1 autocorrelation is {w['lag1_autocorrelation']:.2f} (white noise: 0).")
        L.append("")
    for k, name in figs.items():
        if k.startswith("fit_"):
            L.append(f"![{k}]({name})")
    if "spectra" in figs:
        L += ["", f"![residual spectra]({figs['spectra']})"]
    L += ["", "## 2. Why: the evidence", ""]
    for rd in diag.rounds:
        L.append(f"Round {rd['round']} (residual excess over noise {rd['excess_over_noise']:.2f}):")
        L.append("")
        L.append("| effect | score | evidence |")
        L.append("| --- | --- | --- |")
        for r in rd["ranking"]:
            L.append(f"| {r['effect']} | {r['score']:.2f} | {r['evidence']} |")
        L.append("")
    if "evidence" in figs:
        L += [f"![evidence]({figs['evidence']})", ""]
    L += ["## 3. What was added, and how much better", "",
          "Each candidate was fitted; its gain is measured on tests not used for fitting (leave-one-test-out), "
          "z is the significance of the held-out improvement against the noise (block test), ΔBIC the change "
          "of the information criterion."
          + (f" Removals (`unsupported:<effect>`, a documented effect taken out) follow the removal rule: "
             f"{diag.to_dict()['removal_rule']}." if documented else ""), "",
          "| effect | extension or removal | held-out NRMSE before | after | gain | z | ΔBIC | accepted |",
          "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for x in diag.findings:
        L.append(f"| {x.effect} | {x.extension} | {x.nrmse_before:.4f} | {x.nrmse_after:.4f} | {100 * x.gain:+.1f} % "
                 f"| {x.z:.1f} | {x.delta_bic:.0f} | "
                 f"{'**yes**' if x.accepted else 'withdrawn (backward check)' if x.withdrawn else 'no'} |")
    L += ["", "## 4. Final model", "", f"{f['model']}.", "", _fmt_params(f["params"], f.get("param_units", {})), ""]
    text = "\n".join(L) + "\n"
    atomic_write_text(out / "report.md", text)
    return out / "report.md"
