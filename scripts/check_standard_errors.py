"""Linearised Monte Carlo of stage-1 standard errors (a check of the reported ones).

    python scripts/check_standard_errors.py MODEL.yaml DATASET.yaml SPEC.yaml RESULT.json
        [--noise 0.02] [--draws 300] [--seed 0] [--out out/check_standard_errors.json]

At the identified parameters of RESULT.json (written by ``drakeiso identify``), the Jacobian
of the objective's whitened residuals is computed as drakeiso.identify.core.gauss_newton_errors
does (error-controlled at the spec's ``final_accuracy``, else its fixed step).  Then
``--draws`` realisations of white sensor noise of std ``--noise`` × each channel's RMS (the
noise model of scripts/make_solarino_dataset.py) are pushed through the same chain as the
data: the channel combination (``channels: centre_of_mass``), the zero-phase low-pass, the
skipped start, the whitening and one Gauss–Newton step δθ = −(JᵀJ)⁻¹Jᵀε.  The standard
deviation of δθ over the draws is the estimator's spread under that noise model; the same
spread is also computed in closed form (δθ is linear in the noise: "exact_sd").  Printed and
written next to the reported standard errors (same units as each parameter).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main(argv=None):
    from drakeiso.identify.core import lowpass, whitened_jacobian
    from drakeiso.identify.stage1 import DiagramProblem
    from drakeiso.io.atomic import atomic_write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("dataset")
    ap.add_argument("spec")
    ap.add_argument("result")
    ap.add_argument("--noise", type=float, default=0.02, help="noise std as a fraction of each channel's RMS")
    ap.add_argument("--draws", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=REPO / "out" / "check_standard_errors.json")
    a = ap.parse_args(argv)

    pr = DiagramProblem(a.model, a.dataset, a.spec)
    o = pr.opts
    pr.set_fit_window(o.fit_window_s)
    pr.set_integrator(0.0, o.final_accuracy) if o.final_accuracy > 0 else pr.set_integrator(o.step_s, o.accuracy)
    res = json.loads(Path(a.result).read_text())
    vals = np.array([res["parameters"][p.name] for p in pr.params])
    ob = pr.objective
    _, scale, _, J, _, _ = whitened_jacobian(pr, vals, pr.params, ob)  # as gauss_newton_errors
    G = np.linalg.pinv(J.T @ J) @ J.T
    rng = np.random.default_rng(a.seed)
    draws = []
    for _ in range(a.draws):
        eps = []
        for t in pr.dataset.tests:
            raw = pr._measured(t)
            rms = np.sqrt(np.mean(raw ** 2, axis=0)) / np.sqrt(1.0 + a.noise ** 2)  # of the whole record
            n = a.noise * rms * rng.standard_normal((pr.n_fit[t.name], raw.shape[1]))
            comb = pr._combination(t)
            y = lowpass(n if comb is None else n @ comb[1].T, ob.fs, ob.fc)[ob.start:]
            eps.append((-y / scale[t.name])[:, ob.w[t.name] > 0].ravel())
        draws.append(-G @ np.concatenate(eps))
    sd = np.std(draws, axis=0)
    # the same spread in closed form: δθ = −G·ε is linear in the sensor noise, so
    # cov = Σ_tests Σ_sensors σ_s²·(Fᵀ·u_s)(Fᵀ·u_s)ᵀ with u_s(t) = Σ_c G_(t,c)·comb_cs/scale_c and
    # F the objective's low-pass and skipped start as a matrix (Objective.filter_transpose)
    cov, i = np.zeros((len(vals),) * 2), 0
    for t in pr.dataset.tests:
        raw = pr._measured(t)
        rms = np.sqrt(np.mean(raw ** 2, axis=0)) / np.sqrt(1.0 + a.noise ** 2)
        comb = pr._combination(t)
        C = np.eye(raw.shape[1]) if comb is None else np.asarray(comb[1], float)  # channels × sensors
        used = np.flatnonzero(ob.w[t.name] > 0)
        n_fit = pr.n_fit[t.name]
        m = (n_fit - ob.start) * len(used)
        Gt = G[:, i:i + m].reshape(len(vals), -1, len(used)) / scale[t.name][used]  # (p, n_fit − start, channels)
        i += m
        X = (Gt @ C[used]).transpose(1, 0, 2)  # (n_fit − start, p, sensors)
        U = ob.filter_transpose(t.name, X.reshape(len(X), -1)).reshape(-1, *X.shape[1:]) * (a.noise * rms)
        cov += np.einsum("tps,tqs->pq", U, U)
    exact = np.sqrt(np.diag(cov))
    rows = {}
    for p, v, s, x in zip(pr.params, vals, sd, exact):
        rep = res["standard_errors"][p.name]
        rows[p.name] = {"estimate": float(v), "reported_se": rep, "monte_carlo_sd": float(s),
                        "exact_sd": float(x), "ratio_exact_sd_to_reported": float(x / rep) if rep > 0 else float("inf"),
                        "ratio_sd_to_reported": float(s / rep) if rep > 0 else float("inf")}
        print(f"{p.name:12s} reported SE {rep:.3e}   Monte-Carlo SD {s:.3e} (ratio {s / rep:.2f})   "
              f"exact SD {x:.3e} (ratio {x / rep:.2f})")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(a.out, {"noise": a.noise, "draws": a.draws, "seed": a.seed, "parameters": rows})
    print(a.out)


if __name__ == "__main__":
    main()
