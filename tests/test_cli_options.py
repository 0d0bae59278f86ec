"""Command-line options: help texts, integrators, --max-step, warnings, progress lines,
unknown-field locations, the shipped synthetic record and the spectra command (in-process
``drakeiso.cli.main``)."""
from __future__ import annotations

import argparse
import io
import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drakeiso.cli import INTEGRATORS, build_parser, main, simulator_config

REPO = Path(__file__).resolve().parents[1]
SOLARINO = REPO / "models" / "solarino" / "solarino_thm_ccfm.yaml"
def _make_pulse() -> Path:
    """The synthetic record of scripts/make_synthetic_motion.py, written to a temporary folder."""
    import tempfile
    out = Path(tempfile.mkdtemp(prefix="drakeiso_pulse_")) / "synthetic_pulse.AT2"
    subprocess.run([sys.executable, str(REPO / "scripts" / "make_synthetic_motion.py"), "--out", str(out)],
                   check=True, capture_output=True, timeout=120)
    return out


PULSE = _make_pulse()


def _actions(parser, path=()):
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from _actions(sub, path + (name,))
        elif not isinstance(a, argparse._HelpAction):
            yield path, a


def test_every_option_has_help():
    missing = [(" ".join(p), a.option_strings or a.dest) for p, a in _actions(build_parser()) if not a.help]
    assert not missing, missing
    commands = {p[0] for p, _ in _actions(build_parser()) if p}
    assert {"simulate", "modes", "spectra", "export-opensees"} <= commands


@pytest.mark.parametrize("name", sorted(INTEGRATORS))
def test_listed_integrators_run_the_building(name):
    """Every listed integrator integrates a short rigid release (no Drake failure) and the
    base moves towards the centre."""
    import dataclasses as dc

    from drakeiso.io.model_file import load_model
    from drakeiso.simulate import Excitation, Runner

    args = argparse.Namespace(integrator=name, accuracy=None, max_step=0.002, fixed_step=False)
    cfg = simulator_config(args)
    model = dc.replace(load_model(SOLARINO), rigid=True)
    res = Runner(model, Excitation.release(0.113), cfg).run(0.2, 0.01, energy=False)
    assert 0.05 < res.plant_state[-1, 0] < 0.113


@pytest.mark.parametrize("name, text", [("rk4", "no classical RK4"), ("implicit_euler", "implicit"),
                                        ("radau3", "implicit"), ("nonsense", "unknown integrator")])
def test_unsupported_integrators_are_refused(tmp_path, capsys, name, text):
    rc = main(["simulate", str(SOLARINO), "--release", "0.1", "--duration", "0.1", "--out", str(tmp_path),
               "--integrator", name])
    err = capsys.readouterr().err
    assert rc == 2 and "--integrator" in err and text in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def _rigid_run(cfg, duration_s=0.1):
    import dataclasses as dc

    from drakeiso.io.model_file import load_model
    from drakeiso.simulate import Excitation, Runner

    model = dc.replace(load_model(SOLARINO), rigid=True)
    return Runner(model, Excitation.release(0.1), cfg).run(duration_s, 0.01, energy=False)


def test_max_step_sets_the_fixed_step_and_accuracy_warns(caplog):
    """rk2 has no error control: it takes exactly duration/--max-step steps, and an
    --accuracy given with it is reported as ignored."""
    args = build_parser().parse_args(["simulate", str(SOLARINO), "--release", "0.1", "--duration", "0.1",
                                      "--out", "x", "--integrator", "rk2", "--max-step", "0.002",
                                      "--accuracy", "1e-3"])
    with caplog.at_level(logging.WARNING, logger="drakeiso.plausibility"):
        cfg = simulator_config(args)
    assert any("--accuracy" in r.getMessage() and "ignored" in r.getMessage() for r in caplog.records)
    assert cfg.integration_scheme == "runge_kutta2" and not cfg.use_error_control
    assert _rigid_run(cfg).steps == 50


def test_max_step_bounds_an_error_controlled_run():
    args = build_parser().parse_args(["simulate", str(SOLARINO), "--release", "0.1", "--duration", "0.1",
                                      "--out", "x", "--max-step", "0.001", "--accuracy", "1e-2"])
    cfg = simulator_config(args)
    assert cfg.use_error_control and cfg.max_step_size == 0.001
    assert _rigid_run(cfg).steps >= 100
    fixed = simulator_config(build_parser().parse_args(["simulate", str(SOLARINO), "--duration", "0.1",
                                                        "--out", "x", "--max-step", "0.005", "--fixed-step"]))
    assert _rigid_run(fixed).steps == 20


def test_vertical_record_without_vertical_dof_warns(caplog):
    from drakeiso.cli import _warn_no_vertical
    from drakeiso.diagram import MakeIsolatedBuildingDiagram
    from drakeiso.io.model_file import load_model

    args = argparse.Namespace(model=str(SOLARINO), ground_motion_z=str(PULSE))
    with caplog.at_level(logging.WARNING, logger="drakeiso.plausibility"):
        _warn_no_vertical(args, MakeIsolatedBuildingDiagram(load_model(SOLARINO)))
        n = len(caplog.records)
        fps = REPO / "models" / "fps_block" / "fps_block.yaml"
        _warn_no_vertical(argparse.Namespace(model=str(fps), ground_motion_z=str(PULSE)),
                          MakeIsolatedBuildingDiagram(load_model(fps)))
    assert n == 1 and "no effect" in caplog.records[0].getMessage()
    assert len(caplog.records) == 1  # an FPS model has a vertical DOF: no warning


def test_progress_line_and_eta():
    from drakeiso.progress import Progress, simulator_monitor

    now = [0.0]
    buf = io.StringIO()
    p = Progress("simulate m", 20.0, "s", every_s=5.0, stream=buf, enabled=True, clock=lambda: now[0])
    now[0] = 2.0
    assert not p.update(1.0)  # less than every_s since the start
    now[0] = 10.0
    assert p.update(5.0)
    assert buf.getvalue().strip() == "simulate m: 5/20 s (25 %), 10 s elapsed, ETA 30 s"
    now[0] = 12.0
    assert not p.update(6.0)
    # as a Simulator monitor on a real run: lines at every step when every_s = 0
    import dataclasses as dc

    from drakeiso.io.model_file import load_model
    from drakeiso.simulate import Excitation, Runner

    buf2 = io.StringIO()
    q = Progress("run", 0.05, "s", every_s=0.0, stream=buf2, enabled=True)
    runner = Runner(dc.replace(load_model(SOLARINO), rigid=True), Excitation.release(0.1))
    runner.simulator.set_monitor(simulator_monitor(q))
    runner.run(0.05, 0.01, energy=False)
    lines = buf2.getvalue().splitlines()
    assert len(lines) >= 3 and lines[-1].startswith("run: 0.05/0.05 s (100 %)")


def test_unknown_field_error_names_its_location(tmp_path, capsys):
    text = (REPO / "models" / "solarino" / "solarino_bearings.yaml").read_text()
    bad = text.replace("{name: R02, position_m: [6.0, -5.0], hysteresis: {model: THM,",
                       "{name: R02, position_m: [6.0, -5.0], hysteresis: {model: THM, k9: 3,")
    assert bad != text
    (tmp_path / "m.yaml").write_text(bad)
    (tmp_path / "stiffness.csv").write_text((REPO / "models" / "solarino" / "stiffness.csv").read_text())
    assert main(["modes", str(tmp_path / "m.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("isolation.bearings[3].hysteresis.k9: unknown field"), err


def test_synthetic_record_is_reproducible(tmp_path):
    """The script writes the same bytes on every run; the record is at rest at the end."""
    from drakeiso.io.at2 import G, read_at2

    out = tmp_path / "pulse.AT2"
    r = subprocess.run([sys.executable, str(REPO / "scripts" / "make_synthetic_motion.py"), "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes() == PULSE.read_bytes()
    rec = read_at2(PULSE)
    assert rec.pga_m_s2 == pytest.approx(0.30 * G, rel=1e-12)
    a = rec.acceleration_m_s2
    v_end = np.sum(0.5 * (a[1:] + a[:-1])) * rec.dt_s
    assert abs(v_end) < 1e-9


@pytest.mark.integration
def test_tour_ground_motion_command_runs(tmp_path):
    """The shipped record drives simulate (the tour's command, shortened)."""
    out = tmp_path / "pulse"
    assert main(["simulate", str(SOLARINO), "--rigid", "--ground-motion", str(PULSE), "--duration", "0.5",
                 "--out", str(out)]) == 0
    from drakeiso.io.at2 import read_at2
    from drakeiso.recorder import read_table

    cols = read_table(out / "histories.parquet")
    rec = read_at2(PULSE)
    ref = np.interp(cols["time_s"], rec.time_s, rec.acceleration_m_s2)
    assert np.max(np.abs(cols["ground_ax_m_s2"] - ref)) <= 1e-9 * rec.pga_m_s2
    assert np.max(np.abs(cols["base_shear_x_N"])) > 0


def test_spectra_command_writes_the_input_spectrum(tmp_path):
    from drakeiso.io.at2 import read_at2
    from drakeiso.spectra import response_spectrum

    assert main(["spectra", "--ground-motion", str(PULSE), "--periods", "0.01,0.5,2", "--out", str(tmp_path)]) == 0
    with open(tmp_path / "spectra.csv") as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(tmp_path / "spectra.csv", delimiter=",", skiprows=1)
    rec = read_at2(PULSE)
    ref = response_spectrum("x", rec.acceleration_m_s2, rec.dt_s, [0.01, 0.5, 2.0], 0.05)
    assert header[:2] == ["period_s", "ground/synthetic_pulse/Sa_m_s2"]
    assert np.allclose(data[:, 1], ref.pseudo_acceleration_m_s2, rtol=1e-9)
    # a rigid SDOF (T = 0.01 s << 0.1 s of the record's content) follows the ground: S_a -> PGA
    assert data[0, 1] == pytest.approx(rec.pga_m_s2, rel=0.02)
    assert (tmp_path / "spectra.png").stat().st_size > 5000


def test_lm_progress_lines_with_eta():
    """The Levenberg–Marquardt hook: one line per trial batch with the iteration count and
    an ETA from the wall time per iteration (on a real LM run of a quadratic)."""
    from drakeiso.optimize import Damping, Point, levenberg_marquardt
    from drakeiso.progress import lm_progress

    now = [0.0]
    buf = io.StringIO()

    def clock():
        now[0] += 1.0  # one wall second per call
        return now[0]

    log = lm_progress("polish", 4, stream=buf, enabled=True, clock=clock)
    target = np.array([0.3, 0.7])

    def evaluate(xs):
        return [Point(float((x - target) @ (x - target)), x - target) for x in xs]

    x, p, it = levenberg_marquardt(evaluate, lambda x, p: np.eye(2), np.array([0.9, 0.1]),
                                   evaluate([np.array([0.9, 0.1])])[0], 4, Damping(1e-3, (1e-2, 1.0)), 1e-12, log=log)
    lines = buf.getvalue().splitlines()
    assert lines and lines[0].startswith("polish: LM iteration 1/4, cost 0.72 -> best trial")
    assert all("ETA" in ln for ln in lines)
    assert np.allclose(x, target, atol=1e-3)


def test_eta_timer_extrapolates_wall_time():
    from drakeiso.progress import eta_timer

    now = [100.0]
    eta = eta_timer(8, clock=lambda: now[0])
    now[0] = 130.0
    assert eta(2) == "30 s elapsed, ETA 90 s"
    assert eta(0).endswith("ETA ?")
