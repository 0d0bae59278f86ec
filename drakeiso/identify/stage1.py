"""Stage 1 of seed 000 (Section 2), and any identification that simulates the whole diagram.

The simulated system is the Drake diagram of drakeiso.diagram, built ONCE per test; a
candidate's values are written into the model spec, re-resolved (so derived quantities such
as k_i = M·(2π f_i)² follow) and pushed into the bearing systems' numeric parameters and
the condensed stiffness's [λk, λc] in the context; per-test release amplitudes u0 go into
the initial conditions.  Nothing is rebuilt between evaluations.
"""
from __future__ import annotations

import copy
import dataclasses as dc
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from drakeiso.diagram import MakeIsolatedBuildingDiagram, _bank_specs
from drakeiso.errors import InputError
from drakeiso.identify.core import Objective
from drakeiso.identify.params import TEST_U0_PATH, load_spec, set_path
from drakeiso.io.dataset import check_uniform_sampling, load_dataset
from drakeiso.io.model_file import _load_spec, model_from_spec
from drakeiso.simulate import Excitation, Runner


INFEASIBLE = 1e6
"""Objective of a candidate that is not a valid model (or fails to integrate)."""


def _excitation(test) -> Excitation:
    if test.kind == "release":
        return Excitation.release(test.initial_displacement_m or 0.0, test.direction)
    if test.kind == "ground_motion":
        return Excitation.ground_motion(test.time_s - test.time_s[0], test.ground_m_s2)
    return Excitation("free")


@dc.dataclass
class ProblemFactory:
    """Picklable recipe of a stage-1 problem (workers rebuild the Drake objects)."""

    model_path: str
    dataset_path: str
    spec_path: str
    tests: list | None = None  # subset of test names (None: all)

    def __call__(self):
        return DiagramProblem(self.model_path, self.dataset_path, self.spec_path, self.tests)


def load_problem_inputs(model_path, dataset_path, spec_path, tests=None):
    """Model spec, validated model, dataset, parameters and options; all checks up front."""
    mspec = _load_spec(Path(model_path))
    model = model_from_spec(mspec, Path(model_path))
    ds = load_dataset(dataset_path, known_channels=set(model.sensor_names()),
                      ignored_channels=set(model.ignored_channels))
    if tests:
        missing = [t for t in tests if t not in [x.name for x in ds.tests]]
        if missing:
            raise InputError(dataset_path, "tests", f"unknown tests {missing}")
        ds = dc.replace(ds, tests=[t for t in ds.tests if t.name in tests])
    check_uniform_sampling(ds)
    nominal = {t.name: (t.initial_displacement_m or 0.0) for t in ds.tests}
    params, opts = load_spec(spec_path, mspec, [t.name for t in ds.tests], nominal)
    if opts.superstructure:
        if opts.superstructure not in ("rigid", "flexible"):
            raise InputError(spec_path, "options.superstructure", "must be rigid or flexible")
        mspec.superstructure.model = opts.superstructure
        model = model_from_spec(mspec, Path(model_path))
    return mspec, model, ds, params, opts


class DiagramProblem:
    """Predictions of the Drake diagram for parameter values, and their objective."""

    def __init__(self, model_path, dataset_path, spec_path, tests=None):
        self.model_path = Path(model_path)
        self.mspec, self.model, self.dataset, self.params, self.opts = load_problem_inputs(
            model_path, dataset_path, spec_path, tests)
        cfg = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=self.opts.accuracy,
                              max_step_size=0.01, publish_every_time_step=False)
        self.runners = {}
        for t in self.dataset.tests:
            b = MakeIsolatedBuildingDiagram(self.model)
            self.runners[t.name] = Runner(b, _excitation(t), cfg)
        fs = self.dataset.tests[0].sample_rate_hz
        self.objective = Objective({t.name: self._measured(t) for t in self.dataset.tests}, fs,
                                   {t.name: self._channels(t) for t in self.dataset.tests},
                                   self.opts.lowpass_hz, self.opts.skip_s, self.opts.weights)

    def _channels(self, test):
        known = set(self.model.sensor_names())
        return [c for c in test.channel_names if c in known]

    def _measured(self, test):
        idx = [test.channel_names.index(c) for c in self._channels(test)]
        return test.accelerations_m_s2[:, idx]

    def model_for(self, values):
        """The resolved BuildingModel for parameter values (shared parameters only)."""
        spec = copy.deepcopy(self.mspec)
        for p, v in zip(self.params, values):
            if p.path != TEST_U0_PATH:
                set_path(spec, p.path, float(v))
        return model_from_spec(spec, self.model_path)

    def predict(self, values) -> dict:
        model = self.model_for(values)
        banks = _bank_specs(model)
        u0 = {p.test: float(v) for p, v in zip(self.params, values) if p.path == TEST_U0_PATH}
        out = {}
        for t in self.dataset.tests:
            r = self.runners[t.name]
            b = r.building
            for kind, bank in b.banks.items():
                bank.set_params(r.subcontext(bank), np.array(banks[kind][2]))
            if b.stiffness is not None:
                b.stiffness.set_lambdas(r.subcontext(b.stiffness), model.lambda_k, model.lambda_c)
            if t.name in u0:
                r.excitation = dc.replace(r.excitation, initial_displacement_m=u0[t.name])
            res = r.run(float(t.time_s[-1] - t.time_s[0]), t.dt_s, energy=False)
            names = res.sensor_names
            out[t.name] = res.sensor_accelerations_m_s2[:, [names.index(c) for c in self._channels(t)]]
        return out

    def objective_of(self, values) -> float:
        try:
            return self.objective.fit(self.predict(values)).objective
        except InputError:  # the candidate violates the model's constraints (e.g. k1 ≥ k0)
            return INFEASIBLE
        except RuntimeError:  # integrator failure for a wild candidate
            return INFEASIBLE
