"""The narrative of Oliveto et al. (2017), told by the diagnosis on the synthetic Solarino dataset.

    python scripts/solarino_story.py [--out docs/solarino_story] [--duration 20] [--rate 100]
        [--noise 0.02] [--tests test3,test5,test6,test7,test8] [--rounds 5]

1. Makes the synthetic Solarino release tests (scripts/make_solarino_dataset.py: THM + CCFM
   isolation of Table 1, flexible superstructure with λk = 0.3387, λc = 0.0242, 07 in Y for
   tests 3 and 5 and in X for tests 6–8), with noise and channel offsets.
2. Runs ``drakeiso diagnose`` from the documented model file (models/solarino/
   solarino_thm_ccfm.yaml, which documents 07 in Y): rigid baseline → findings (the
   post-release burst names ``superstructure_flexibility``) → extended model → gain.
3. Section 7: the reaction of the isolation system reconstructed with Eq. 6 from the measured
   accelerations and the identified λk, λc (translation and rotation), against the rigid (SDOF)
   reaction; then the superstructure driven by each reaction, and the gain (Fig. 12).
Writes OUT/story.md (linked from the README), OUT/diagnosis/ (report.md, diagnosis.json,
figures), OUT/reaction.png, OUT/story.json.
"""
import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "solarino_story")
    ap.add_argument("--duration", type=float, default=20.0, help="s per test")
    ap.add_argument("--rate", type=float, default=100.0, help="Hz")
    ap.add_argument("--noise", type=float, default=0.02)
    ap.add_argument("--tests", default="", help="subset of test names (default all five)")
    ap.add_argument("--rounds", type=int, default=5, help="rounds of forward selection (DiagnoseOptions.max_rounds): "
                    "the truth hides four effects")
    a = ap.parse_args(argv)
    out = a.out
    # the data stay out of the committed story folder
    data = ROOT / "out" / "solarino_story_data" / f"{a.duration:g}s_{a.rate:g}Hz" / "solarino_release.yaml"
    if not data.exists():
        subprocess.run([sys.executable, str(ROOT / "scripts" / "make_solarino_dataset.py"), "--out", str(data.parent),
                        "--duration", str(a.duration), "--rate", str(a.rate), "--noise", str(a.noise),
                        "--offset", "0.005"], check=True)
    if a.tests:
        import yaml
        m = yaml.safe_load(data.read_text())
        keep = set(a.tests.split(","))
        m["tests"] = [t for t in m["tests"] if t["name"] in keep]
        data = data.with_name("subset.yaml")
        data.write_text(yaml.safe_dump(m, sort_keys=False))

    from drakeiso.diagnose.cli import diagnose
    from drakeiso.diagnose.core import DiagnoseOptions
    from drakeiso.identify.reaction import free_body_comparison, reaction_from_test
    from drakeiso.io.dataset import load_dataset
    from drakeiso.io.model_file import load_model

    model_path = ROOT / "models" / "solarino" / "solarino_thm_ccfm.yaml"
    diag = diagnose(model_path, data, out / "diagnosis", DiagnoseOptions(baseline="stripped", max_rounds=a.rounds))
    fp = diag.final["params"]
    lk, lc = fp.get("lambda_k"), fp.get("lambda_c")
    story = {"principal_effect": diag.principal,
             "accepted": [{"effect": f.effect, "gain": f.gain, "params": f.params} for f in diag.findings if f.accepted],
             "baseline_nrmse": diag.baseline["nrmse"], "final_nrmse": diag.final["nrmse"],
             "truth": {"lambda_k": 0.3387, "lambda_c": 0.0242}, "identified": {"lambda_k": lk, "lambda_c": lc}}
    lines = ["# The Solarino story (Oliveto et al. 2017), told by `drakeiso diagnose`", "",
             f"Synthetic release tests of the Solarino building ({a.duration:.0f} s, {a.rate:.0f} Hz, "
             f"{100 * a.noise:.0f} % noise): truth THM + CCFM isolation (Table 1) under the flexible "
             "superstructure of Table 3 with λk = 0.3387, λc = 0.0242 (Table 4).", "",
             f"1. **Rigid model** (the stage-1 model): NRMSE {diag.baseline['nrmse']:.3f}.",
             "2. **Findings**, in the order forward selection accepted them (each gain against the model "
             "of its round, on held-out tests): "
             + ("; ".join(f"round {f.round}: `{f.effect}` (held-out gain {100 * f.gain:.0f} %)"
                          for f in sorted((f for f in diag.findings if f.accepted), key=lambda f: f.round))
                or "none") + ".",
             f"3. **Final model**: {diag.final['model']}, NRMSE {diag.final['nrmse']:.3f}"
             + (f"; λk = {lk:.4f} (truth 0.3387), λc = {lc:.4f} (truth 0.0242)" if lk else "") + ".",
             ]
    # the isolation identified against the truth the data were made with (Table 1, the model file)
    import yaml
    doc = yaml.safe_load(model_path.read_text())["isolation"]["lumped"]
    truth_iso = {"u_y": doc["hysteresis"]["u_y_m"], "u_B": doc["hysteresis"]["u_B_m"], "f0": doc["hysteresis"]["f0_Hz"],
                 "f1": doc["hysteresis"]["f1_Hz"], "f2": doc["hysteresis"]["f2_Hz"], "u_d0": doc["friction"]["u_d0_m"]}
    units = {"u_y": "m", "u_B": "m", "f0": "Hz", "f1": "Hz", "f2": "Hz", "u_d0": "m"}
    found = {k: fp[k] for k in truth_iso if k in fp}
    story["truth"].update(truth_iso)
    story["identified"].update(found)
    if found:
        lines.append("4. **Isolation** identified (truth of Table 1): " + ", ".join(
            f"{k} = {v:.4g} {units[k]} ({truth_iso[k]:g})" for k, v in found.items())
            + ("" if "u_B" in found else "; no trilinear branch found") + ".")
    lines += ["", "Full report: [diagnosis/report.md](diagnosis/report.md).", ""]
    if lk:
        model = load_model(model_path)
        ds = load_dataset(data, known_channels=set(model.sensor_names()))
        gains = {}
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
        for k, t in enumerate(ds.tests):
            tm = model if t.name in ("test3", "test5") else load_model(model_path.with_name("solarino_thm_ccfm_s2x.yaml"))
            reac = reaction_from_test(tm, t, lk, lc)
            cmp_ = free_body_comparison(tm, t, reac, lk, lc)
            eq6 = float(np.mean([v["eq6"] for v in cmp_.values()]))
            rig = float(np.mean([v["rigid"] for v in cmp_.values()]))
            gains[t.name] = {"nrmse_rigid_reaction": rig, "nrmse_eq6_reaction": eq6, "gain": 1 - eq6 / rig}
            if k == 0:
                axes[0].plot(t.time_s, reac.rigid[:, 0] / 1e3, "C1", lw=0.7, label="rigid (SDOF) reaction")
                axes[0].plot(t.time_s, reac.flexible[:, 0] / 1e3, "C0", lw=0.7, label="Eq. 6 reaction")
                axes[0].set_ylabel("F_x [kN]")
                axes[0].legend(fontsize=8)
                if "rz" in model.dofs:
                    j = model.dofs.index("rz")
                    axes[1].plot(t.time_s, reac.flexible[:, j] / 1e3, "C0", lw=0.7, label="Eq. 6 moment")
                    axes[1].set_ylabel("M_z [kN·m]")
                axes[1].set_xlabel("time since release [s]")
                fig.suptitle(f"{t.name}: reaction of the isolation system on the superstructure (cf. Figs. 5, 11)")
        fig.tight_layout()
        fig.savefig(out / "reaction.png", dpi=110)
        plt.close(fig)
        story["reaction"] = gains
        g = np.mean([v["gain"] for v in gains.values()])
        lines += ["## Section 7: the reaction of the isolation system", "",
                  "The reaction reconstructed from the measured accelerations with Eq. 6 (translation and the "
                  "rotation about the vertical axis, with its high-frequency content) against the rigid "
                  "model's M·a_b:", "", "![reaction](reaction.png)", "",
                  "Driving the free-body superstructure with each reaction (Fig. 12), mean NRMSE over the channels:",
                  "", "| test | rigid reaction | Eq. 6 reaction | gain |", "| --- | --- | --- | --- |"]
        for n, v in gains.items():
            lines.append(f"| {n} | {v['nrmse_rigid_reaction']:.3f} | {v['nrmse_eq6_reaction']:.3f} | "
                         f"{100 * v['gain']:.0f} % |")
        lines += ["", f"Mean gain of the Eq. 6 reaction: {100 * g:.0f} %.", ""]
    (out / "story.md").write_text("\n".join(lines) + "\n")
    (out / "story.json").write_text(json.dumps(story, indent=2, default=float))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
