"""The parameter-spec file of an identification: what to identify, where it lives, bounds.

    parameters:
      - {name: u_y, path: isolation.lumped.hysteresis.u_y_m, lower: 0.005, upper: 0.05, scale: log}
      - {name: f0, path: isolation.lumped.hysteresis.f0_Hz, lower: 0.3, upper: 1.0}
      - {name: u0, path: test.initial_displacement, lower: 0.03, upper: 0.2, per_test: true}
    options:
      seed: 1
      lowpass_hz: 2.0

``path`` is a dotted path into the model YAML (list items as ``bearings[3]``), or
``test.initial_displacement`` for the release amplitude of each test.  ``per_test: true``
makes one copy of the parameter per test (named ``u0[test5]``).  Values are in the units of
the field the path names (SI, as the model schema says).

One parameter may set several fields (:func:`apply_paths`, :func:`model_fields`):

- ``a;b``: every path listed (tied values), e.g. one u_y for two bearings;
- a list selector: ``isolation.bearings[*].hysteresis.u_y_m`` names the field on every
  bearing that has it (at least one must); ``isolation.bearings[group=G].…`` on every
  bearing of group G (BearingSpec.group, or the law's default name such as
  ``hysteresis:THM`` or ``friction``: drakeiso.io.model_file.bearing_groups), each of which
  must have the field;
- a leading ``*``: the value is a factor (dimensionless) on each field's documented value,
  so the ratios between the fields are kept (``*isolation.bearings[*].hysteresis.k0_N_per_m``:
  one stiffness scale for bearings of different stiffness); its bounds must be > 0;
- a leading ``+``: the value is an offset added to each field's documented value;
- a leading ``^``: the value (in the first field's units) sets the first field, and every
  other field is scaled by the same ratio value / (first field's documented value), so it
  keeps its documented proportion to the first one (``^…friction_force_N;…stick_stiffness_N_per_m``:
  a slider's force with a stick stiffness that follows it); the first field must not be
  documented as 0 and the bounds must have its sign;
- a leading ``~``: each part is ``path@w`` with a weight w (1/unit of the value), and each
  field is multiplied by (1 + value·w), so one value tilts a set of fields by different
  amounts (drakeiso.diagnose.ladder uses it to move a bearing group's centre of stiffness
  without changing its total stiffness).

Every path is checked when the spec is loaded (unknown field or group, a field absent on
a named bearing, a non-number, a factor on a field documented as 0, a factor with
lower <= 0): one-line InputErrors naming the spec file and ``parameters[i].path``.  The
default starting value is the field's documented value (the first field's, for tied
and ``^`` fields), 1 for a factor and 0 for an offset or a weighted tilt.
"""
import copy
import dataclasses as dc
import math
import re
import typing
from pathlib import Path

import numpy as np
from drakeiso.errors import InputError
from drakeiso.io.typed_yaml import check_unique_name, load_typed_yaml


@dc.dataclass
class ParameterSpec:
    """One identified quantity."""

    name: str = ""
    path: str = ""
    """Dotted path into the model YAML, or test.initial_displacement (m)."""
    lower: float = 0.0
    """Lower bound, in the units of the field."""
    upper: float = 0.0
    """Upper bound, in the units of the field."""
    scale: str = "linear"
    """``linear`` or ``log`` (search in log space; needs lower > 0)."""
    per_test: bool = False
    """One value per test (e.g. u0) instead of one shared value."""
    initial: float = float("nan")
    """Starting value (default: the model's value, or the geometric/arithmetic mid-point)."""
    initial_per_test: dict[str, float] = dc.field(default_factory=dict)
    """A per-test parameter's starting value per test name (overrides ``initial`` for the
    tests it names)."""


@dc.dataclass
class IdentifyOptions:
    """Optimiser and objective settings."""

    seed: int = 1
    sigma0: float = 0.25
    """Initial step size in the normalised [0, 1] parameter space."""
    popsize: int = 0
    """Initial population (0: CMA-ES default 4 + 3 ln n); doubled at each restart (IPOP)."""
    restarts: int = 2
    polish_iterations: int = 0
    """Levenberg–Marquardt iterations on the residuals after the CMA-ES search (0: none);
    each costs one batched simulation of n + 4 candidates (forward-difference Jacobian and
    three damping values).  The objective is a sum of squares, so near the optimum this
    converges much faster than the evolution strategy."""
    polish_step_s: float = 0.0
    """Fixed RK3 step of the Levenberg–Marquardt refinements, s (0: ``step_s``; with
    ``final_accuracy`` a short error-controlled refinement follows on the final window).  The forward differences need
    a smoother objective than the evolution strategy: at the Solarino search step of 5 ms
    the residuals jump with the discretised stick–slip switching and LM stalled at 3.6× the
    optimum's J; at 2 ms it converged."""
    polish_tol: float = 1e-9
    """A Levenberg–Marquardt refinement stops early when an accepted step improves J by less
    than this, relatively.  Near the optimum of N effectively independent residuals a
    1-standard-error change of a parameter changes J by ~J/N, so 1e-5 (N ~ 200 for five
    10 s tests low-passed at 2 Hz) stops within a few hundredths of a standard error."""
    max_evaluations: int = 4000
    tol_fun: float = 1e-10
    tol_x: float = 1e-8
    """Stop a CMA-ES run when its steps are below this, in the normalised [0, 1] space
    (1e-4: a parameter is pinned to 1e-4 of its search range)."""
    lowpass_hz: float = 0.0
    """Zero-phase low-pass of simulated AND measured signals before comparison (0: none).
    With a rigid-superstructure model on real data, a cut-off below the first
    superstructure frequency keeps the post-release burst out of the fit."""
    skip_s: float = 0.0
    """Seconds after the release left out of the objective."""
    rest_before_s: float = 0.0
    """Rest, s, put before the measured and the simulated records before the low-pass
    (``lowpass_hz``) and cut off after it (0: none; scipy's odd extension of the record then
    applies at its start).  A released building was held still: its acceleration steps at
    the release from 0 to the release force over the mass.  The low-pass then sees that step
    in both signals instead of extending the first sample.  The simulation is at rest there
    (zeros); the measured record gets its own samples from before the release where the
    dataset has them (a manifest's ``release_time_s``: TestData.pre_release_m_s2), zeros
    otherwise.  With the odd extension, the one smoothed sample at the release set the
    low-passed start (J at the truth 0.08 on clean OpenSees-made data, nearly all of it there)."""
    release_sample: str = "midpoint"
    """With ``rest_before_s`` > 0, what a record's sample at the release instant holds:
    ``midpoint``, half the step from rest to the released acceleration, which is what an
    anti-alias filter of the recorder (every real accelerometer record) makes of a step
    that falls on a sample (zero-phase: exactly half; OpenSees-made records at 80 Hz / 200 Hz:
    0.57 of the step on the first sample, the rest in the filter's ringing); the simulated
    first sample is halved accordingly.  ``instant``: the released value itself, for records
    sampled without a filter (drakeiso's own ``simulate``).  On five clean OpenSees-made
    Solarino releases J at the truth was 6.0e-5 with ``instant`` and 4.7e-6 with
    ``midpoint``: the full first sample puts half a sample of the released force too much
    impulse into the low-passed start, which biased u_y and the u0 by 0.3 %."""
    fit_window_s: float = 0.0
    """End of the fit window, s after the start of each record (0: the whole record); the
    candidates are simulated up to there only.  A release test of the Solarino building is
    at rest again ~10 s after the release: the quiet tail of a 30 s record holds only noise
    and costs two thirds of the simulation."""
    window_schedule_s: typing.List[float] = dc.field(default_factory=list)
    """Coarse-to-fine fit windows, s, shortest first, each shorter than ``fit_window_s``
    (empty: none).  The CMA-ES search (with its IPOP restarts) runs on the first window,
    where one or two isolation cycles cannot be matched a whole period out of phase, so the
    objective has one basin; Levenberg–Marquardt (``polish_iterations``, required) then
    refines the optimum on each following window and finally on ``fit_window_s``.  Over
    five cycles a 10 % frequency error shifts the last cycle by half a period: searched
    there directly, the objective has many local minima (see the README's Identification
    section for the measured effect)."""
    weights: typing.Dict[str, float] = dc.field(default_factory=dict)
    """Channel weights (default 1).  With ``channels: centre_of_mass`` the keys are the
    combined channels (cm_x, cm_y, cm_rz), and a sensor of weight 0 is left out of the
    combination."""
    release_coordinate: str = "displacement"
    """How the search (CMA-ES and Levenberg–Marquardt) moves each release amplitude u0
    (test.initial_displacement): ``displacement`` linearly (log) between its bounds, or
    ``force``: through the lumped hysteretic device's virgin-loading force per unit mass at
    the release, g(u0) = ω0²·min(u0, u_y) + ω1²·(min(u0, u_B) − u_y)⁺ + ω2²·(u0 − u_B)⁺
    (m/s², ω_i = 2π·f_i; BHM: no third branch): the coordinate is g, linear between
    g(lower) and g(upper) of the STARTING u_y, u_B, f0, f1, f2, and u0 = g⁻¹ under the
    candidate's own ones (clipped to u0's bounds; :func:`values_of`).  g(u0) plus the friction
    force is the first sample of the released acceleration, which the data pin down; with
    u0 itself searched, a release beyond u_B trades u0 against f2 along a curved valley
    (same g, u0 up, f2 down).  Reported values and standard errors stay in u0 (m).  On
    the clean five-test OpenSees-made Solarino data (rest_before_s 2 s) CMA-ES was not faster
    with it (J 1.5e-3 after 2060 evaluations, 2.6e-4 after ~2000 with ``displacement``)."""
    channels: str = "sensors"
    """What the objective compares: ``sensors`` (every accelerometer channel), or
    ``centre_of_mass``: the building's centre-of-mass acceleration and rotational
    acceleration combined from all floors' accelerometers with the floor masses
    (drakeiso.identify.base_motion.centre_of_mass_map).  By momentum balance these are the
    isolation system's resultant force and moment over the building's mass and inertia,
    whatever the superstructure does, so a rigid-superstructure model can be fitted to a
    flexible building's release without the post-release burst (which is in every floor's
    signal but cancels in the mass-weighted sum) and without leaving out the first half
    second, where the release amplitudes and the third hysteresis branch show."""
    step_s: float = 0.002
    """Fixed RK3 step used during the search, s (batched candidates share the integrator,
    so error control would step for the worst copy); 0: error-controlled RK3 at ``accuracy``."""
    accuracy: float = 1e-4
    """Integrator accuracy when ``step_s`` is 0."""
    scheme: str = "auto"
    """How the fits integrate when ``step_s`` > 0: ``newmark`` (the fixed-step implicit scheme
    of drakeiso.newmark at ``newmark_step_s``), ``rk3`` (fixed-step RK3 at ``step_s``), or
    ``auto``: newmark for every model it can step, rk3 otherwise (TFP, Bouc–Wen)."""
    newmark_step_s: float = 0.001
    """Step of the Newmark scheme, s (made smaller, if needed, to divide the records' sample
    interval): the Levenberg–Marquardt refinements, the reported objective and standard errors."""
    newmark_search_step_s: float = 0.0
    """Step of the Newmark scheme during the CMA-ES search, s (0: ``newmark_step_s``).  The
    search only has to reach the refinement's basin: on the five-test Solarino stage 1
    (3 s windows, candidates 5 % off the truth) J at 5 ms differs from J at 1 ms by at most
    0.23 %, and a batch costs 0.3 of the 1 ms one."""
    final_accuracy: float = 0.0
    """If > 0: after the fixed-step refinement on the final window, a short one (at most
    drakeiso.identify.core.FINAL_ITERATIONS iterations), the reported objective, NRMSE and
    standard errors use error-controlled RK3 at this accuracy instead of a fixed step.  On the Solarino release tests the estimates hardly move,
    but the forward differences of a fixed-step run see the discretised stick–slip and
    gave standard errors ~3× too small.  Needs ``polish_iterations`` > 0."""
    workers: int = 0
    """Parallel worker processes (0: all cores)."""
    superstructure: str = ""
    """Override of the model file's superstructure model: ``rigid`` or ``flexible``."""


@dc.dataclass
class SpecFile:
    parameters: typing.List[ParameterSpec] = dc.field(default_factory=list)
    options: IdentifyOptions = dc.field(default_factory=IdentifyOptions)


@dc.dataclass
class Parameter:
    """One coordinate of the search vector."""

    name: str
    path: str
    lower: float
    upper: float
    log: bool
    test: typing.Optional[str]  # test name for per-test parameters
    initial: float
    backbone: typing.Optional[dict] = None
    """options.release_coordinate = force, u0 only: {u_y, u_B, f0, f1, f2} -> ("index", j)
    (the j-th search coordinate) or ("value", v) (the model's fixed value, m or Hz); u_B and
    f2 absent for a BHM device; "range": (g_lo, g_hi), m/s², the coordinate's ends."""

    def to_unit(self, value: float) -> float:
        if self.log:
            return (math.log(value) - math.log(self.lower)) / (math.log(self.upper) - math.log(self.lower))
        return (value - self.lower) / (self.upper - self.lower)

    def from_unit(self, x: float) -> float:
        x = min(max(x, 0.0), 1.0)
        if self.log:
            return math.exp(math.log(self.lower) + x * (math.log(self.upper) - math.log(self.lower)))
        return self.lower + x * (self.upper - self.lower)


_SEG = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(\[(\d+)\])?$")


def get_path(obj, path: str):
    """Value at a dotted path (``a.b[2].c``) of nested dataclasses; KeyError if absent."""
    for seg in path.split("."):
        m = _SEG.match(seg)
        if not m or obj is None or not dc.is_dataclass(obj) or not hasattr(obj, m.group(1)):
            raise KeyError(seg)
        obj = getattr(obj, m.group(1))
        if m.group(3) is not None:
            i = int(m.group(3))
            if not isinstance(obj, list) or i >= len(obj):
                raise KeyError(seg)
            obj = obj[i]
    return obj


def set_path(obj, path: str, value):
    """Set the field at a dotted path in place."""
    head, _, last = path.rpartition(".")
    parent = get_path(obj, head) if head else obj
    m = _SEG.match(last)
    if m.group(3) is not None:
        getattr(parent, m.group(1))[int(m.group(3))] = value
    else:
        setattr(parent, m.group(1), value)


TEST_U0_PATH = "test.initial_displacement"
RELEASE_RAMP_PATH = "release.ramp_s"
"""Path of the release-ramp coordinate T_r (s, one for all release tests): a property of the
test, simulated as the jack's linear release (drakeiso.simulate.Excitation.release_ramp_s),
not a model field: :func:`apply_paths` leaves it out."""
ORIENTATION_PREFIX = "orientation."
"""Paths with this prefix are channel corrections of the diagnosis
(drakeiso.diagnose.problem.ORIENTATION), not model fields: :func:`apply_paths` leaves them out."""

_SELECTOR = re.compile(r"\[(\*|group=([^\]]*))\]")


def path_operator(path: str) -> tuple:
    """(operator, parts) of a parameter path: operator ``*`` (factor), ``+`` (offset), ``~``
    (weighted tilt), ``^`` (proportional) or ``""`` (value), and the ``;``-separated paths
    after it."""
    op = path[:1] if path[:1] in ("*", "+", "~", "^") else ""
    return op, [s.strip() for s in path[len(op):].split(";")]


def weighted_fields(path: str) -> typing.List[typing.Tuple[str, float]]:
    """[(concrete path, weight)] of a ``~`` path (module docstring): each part ``path@w``."""
    out = []
    for part in path_operator(path)[1]:
        field, sep, w = part.rpartition("@")
        if not sep:
            raise ValueError(f"{part!r}: a weighted path ('~') needs '@weight' on every part")
        out.append((field.strip(), float(w)))
    return out


def expand_path(spec, path: str) -> typing.List[str]:
    """Concrete dotted paths of one path with list selectors (module docstring): each
    ``[*]`` becomes every index whose item has the rest of the path, each ``[group=G]``
    every index of a bearing of group G.  ValueError (a one-line reason) if the path or a
    group does not exist, or a bearing of a named group lacks the field."""
    from drakeiso.io.model_file import default_bearing_group

    m = _SELECTOR.search(path)
    if m is None:
        try:
            get_path(spec, path)
        except KeyError as e:
            raise ValueError(f"{path!r} does not exist in the model (no field {e.args[0]!r})") from None
        return [path]
    head, tail = path[: m.start()], path[m.end():]
    try:
        items = get_path(spec, head)
    except KeyError as e:
        raise ValueError(f"{path!r} does not exist in the model (no field {e.args[0]!r})") from None
    if not isinstance(items, list):
        raise ValueError(f"{path!r}: {head!r} is not a list")
    if m.group(2) is None:  # [*]
        out, reason = [], f"no item of {head} has {tail.lstrip('.')!r}"
        for i in range(len(items)):
            try:
                out += expand_path(spec, f"{head}[{i}]{tail}")
            except ValueError as e:
                reason = str(e)
        if not out:
            raise ValueError(f"{path!r}: {reason}")
        return out
    group = m.group(2).strip()
    if not all(hasattr(b, "group") and hasattr(b, "hysteresis") for b in items):
        raise ValueError(f"{path!r}: only a list of bearings has groups")
    groups: typing.Dict[str, typing.List[int]] = {}
    for i, b in enumerate(items):
        groups.setdefault(b.group.strip() or default_bearing_group(b), []).append(i)
    if group not in groups:
        raise ValueError(f"{path!r}: unknown bearing group {group!r} (groups: {', '.join(groups) or 'none'})")
    out = []
    for i in groups[group]:
        try:
            out += expand_path(spec, f"{head}[{i}]{tail}")
        except ValueError:
            raise ValueError(f"{path!r}: bearing {items[i].name or i!r} of group {group!r} has no "
                             f"{tail.lstrip('.')!r}") from None
    return out


def model_fields(spec, path: str, check: bool = True) -> tuple:
    """(operator, concrete paths) of a parameter path (module docstring); ValueError with a
    one-line reason if a field is missing or (``check``) not a number."""
    op, parts = path_operator(path)
    if op == "~":
        parts = [f for f, _ in weighted_fields(path)]
    out = []
    for part in parts:
        if not part:
            raise ValueError(f"{path!r} has an empty path between ';'")
        out += expand_path(spec, part) if _SELECTOR.search(part) or check else [part]
    for f in out if check else ():
        v = get_path(spec, f)
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            raise ValueError(f"{f!r} is not a number in the model")
    return op, out


def apply_paths(spec, params, values):
    """A copy of the model spec with parameter values written into it (module docstring).
    A plain path sets each of its fields to the value; ``+`` adds the value to each field's
    value in the untouched original (e.g. an eccentricity added to every bearing's
    position); ``*`` multiplies each field's value in the spec as updated so far, so two
    factors on one field compound (a stiffness scale times a k2/k1 ratio); ``~``
    multiplies each field ``path@w`` by (1 + value·w), also as updated so far; ``^``
    multiplies each field, as updated so far, by value / (the first field's value in the
    original).  Per-test
    (test.initial_displacement), orientation (``orientation.``) and release-ramp
    (RELEASE_RAMP_PATH) parameters are left out."""
    base, spec = spec, copy.deepcopy(spec)
    for p, v in zip(params, values):
        if p.path in (TEST_U0_PATH, RELEASE_RAMP_PATH) or p.path.startswith(ORIENTATION_PREFIX):
            continue
        op, fields = model_fields(base, p.path, check=False)
        if op == "~":
            for f, w in weighted_fields(p.path):
                set_path(spec, f, float(get_path(spec, f)) * (1.0 + float(v) * w))
            continue
        if op == "^":
            ratio = float(v) / float(get_path(base, fields[0]))
            for f in fields:
                set_path(spec, f, float(get_path(spec, f)) * ratio)
            continue
        for f in fields:
            if op == "*":
                set_path(spec, f, float(get_path(spec, f)) * float(v))
            else:
                set_path(spec, f, float(v) + (float(get_path(base, f)) if op else 0.0))
    return spec


def load_spec(path, model_spec, test_names: typing.List[str], nominal_u0: typing.Dict[str, float]):
    """Read and check a parameter spec against the model spec; returns (parameters, options)."""
    path = Path(path)
    spec = load_typed_yaml(path, SpecFile, "parameter spec")
    if not spec.parameters:
        raise InputError(path, "parameters", "no parameters to identify")
    for fld in ("lowpass_hz", "skip_s", "rest_before_s", "fit_window_s", "step_s", "polish_step_s"):
        if not getattr(spec.options, fld) >= 0:
            raise InputError(path, f"options.{fld}", f"must be >= 0, got {getattr(spec.options, fld)}")
    _check_option_ranges(path, spec.options)
    _check_schedule(path, spec.options)
    if spec.options.channels not in ("sensors", "centre_of_mass"):
        raise InputError(path, "options.channels", f"must be sensors or centre_of_mass, got {spec.options.channels!r}")
    if spec.options.release_sample not in ("midpoint", "instant"):
        raise InputError(path, "options.release_sample",
                         f"must be midpoint or instant, got {spec.options.release_sample!r}")
    if not 0 <= spec.options.polish_tol < 1:
        raise InputError(path, "options.polish_tol", f"must be in [0, 1), got {spec.options.polish_tol}")
    if spec.options.final_accuracy < 0 or (spec.options.final_accuracy > 0 and spec.options.polish_iterations <= 0):
        raise InputError(path, "options.final_accuracy", "must be >= 0, and > 0 needs polish_iterations > 0")
    out, names = [], set()
    for i, p in enumerate(spec.parameters):
        fld = f"parameters[{i}]"
        check_unique_name(path, fld, p.name, names, "parameter")
        if not (math.isfinite(p.lower) and math.isfinite(p.upper)) or p.lower >= p.upper:
            raise InputError(path, f"{fld}.lower", f"bounds must satisfy lower < upper, got [{p.lower}, {p.upper}]")
        if p.scale not in ("linear", "log"):
            raise InputError(path, f"{fld}.scale", "must be linear or log")
        if p.scale == "log" and p.lower <= 0:
            raise InputError(path, f"{fld}.lower", "log scale needs lower > 0")
        if math.isinf(p.initial):
            raise InputError(path, f"{fld}.initial", f"must be a finite number (or left out), got {p.initial}")
        if math.isfinite(p.initial) and not p.lower < p.initial < p.upper:
            from drakeiso.errors import warn_implausible

            warn_implausible(path, f"{fld}.initial", f"{p.initial} is outside the bounds [{p.lower}, {p.upper}]: "
                             "the search starts at their mid-point instead")
        if p.path == TEST_U0_PATH:
            if not p.per_test:
                raise InputError(path, f"{fld}.per_test", f"{TEST_U0_PATH} is per test: set per_test: true")
            for t in p.initial_per_test:
                if t not in test_names:
                    raise InputError(path, f"{fld}.initial_per_test", f"unknown test {t!r} (tests: {', '.join(test_names)})")
            for t in test_names:
                init = p.initial if math.isfinite(p.initial) else nominal_u0.get(t, float("nan"))
                init = float(p.initial_per_test.get(t, init))
                out.append(Parameter(f"{p.name}[{t}]", p.path, p.lower, p.upper, p.scale == "log", t,
                                     _initial(init, p)))
            continue
        try:
            op, fields = model_fields(model_spec, p.path)
        except ValueError as e:
            raise InputError(path, f"{fld}.path", str(e)) from None
        if p.per_test:
            raise InputError(path, f"{fld}.per_test", "only test.initial_displacement can be per test")
        if op == "*":
            if not p.lower > 0:
                raise InputError(path, f"{fld}.lower", f"a factor path (leading '*') needs lower > 0, got {p.lower}")
            zero = [f for f in fields if float(get_path(model_spec, f)) == 0.0]
            if zero:
                raise InputError(path, f"{fld}.path", f"a factor cannot move {zero[0]!r}: the model documents it as 0")
        if op == "^":
            first = float(get_path(model_spec, fields[0]))
            if not p.lower * first > 0 or not p.upper * first > 0:
                raise InputError(path, f"{fld}.lower", f"a proportional path (leading '^') needs bounds of the sign "
                                 f"of {fields[0]!r} (documented {first}), got [{p.lower}, {p.upper}]")
        current = {"*": 1.0, "+": 0.0, "~": 0.0}.get(op, None)
        if current is None:
            current = float(get_path(model_spec, fields[0]))
        init = p.initial if math.isfinite(p.initial) else float(current)
        out.append(Parameter(p.name, p.path, p.lower, p.upper, p.scale == "log", None, _initial(init, p)))
    if spec.options.release_coordinate not in ("displacement", "force"):
        raise InputError(path, "options.release_coordinate",
                         f"must be displacement or force, got {spec.options.release_coordinate!r}")
    if spec.options.release_coordinate == "force":
        _attach_backbone(path, model_spec, out)
    return out, spec.options


_BACKBONE_PATHS = {"u_y": "u_y_m", "u_B": "u_B_m", "f0": "f0_Hz", "f1": "f1_Hz", "f2": "f2_Hz"}
_HYSTERESIS = "isolation.lumped.hysteresis"


def _attach_backbone(path, model_spec, params: typing.List[Parameter]) -> None:
    """Give each u0 parameter the device's backbone (IdentifyOptions.release_coordinate)."""
    field = "options.release_coordinate"
    try:
        kind = get_path(model_spec, f"{_HYSTERESIS}.model")
    except KeyError:
        raise InputError(path, field, "force needs a lumped THM or BHM device (isolation.lumped.hysteresis)") from None
    if kind not in ("THM", "BHM"):
        raise InputError(path, field, f"force needs a THM or BHM lumped device, the model has {kind!r}")
    keys = ["u_y", "f0", "f1"] + (["u_B", "f2"] if kind == "THM" else [])
    index = {p.path: j for j, p in enumerate(params)}
    bb = {}
    for k in keys:
        full = f"{_HYSTERESIS}.{_BACKBONE_PATHS[k]}"
        if full in index:
            bb[k] = ("index", index[full])
        else:
            v = get_path(model_spec, full)
            if not isinstance(v, (int, float)) or not v > 0:
                raise InputError(path, field, f"force needs a positive {full}, the model has {v!r}")
            bb[k] = ("value", float(v))
    start = np.array([q.initial for q in params])
    for p in params:
        if p.path == TEST_U0_PATH:
            if p.log:
                raise InputError(path, field, f"force needs a linear-scale {p.name} (scale: log given)")
            p.backbone = dict(bb)
            b0 = _backbone_of(p, start)
            p.backbone["range"] = (backbone_acceleration(p.lower, b0), backbone_acceleration(p.upper, b0))


def _check_option_ranges(path, o: IdentifyOptions):
    """Every number of the options finite and in its range: sigma0 in (0, 1] (a warning
    above 0.5 of the normalised box), counts >= 0, accuracy in (0, 1), weights >= 0."""
    from drakeiso.errors import warn_implausible

    for fld in dc.fields(o):
        v = getattr(o, fld.name)
        if isinstance(v, float) and not math.isfinite(v):
            raise InputError(path, f"options.{fld.name}", f"must be a finite number, got {v}")
    if not 0 < o.sigma0 <= 1:
        raise InputError(path, "options.sigma0", f"initial step in the normalised [0, 1] box must be in (0, 1], "
                         f"got {o.sigma0}")
    if o.sigma0 > 0.5:
        warn_implausible(path, "options.sigma0", f"{o.sigma0} is more than half the search box (0.1-0.3 usual)")
    for fld in ("popsize", "restarts", "polish_iterations", "workers"):
        if not getattr(o, fld) >= 0:
            raise InputError(path, f"options.{fld}", f"must be >= 0, got {getattr(o, fld)}")
    if not o.max_evaluations >= 1:
        raise InputError(path, "options.max_evaluations", f"must be >= 1, got {o.max_evaluations}")
    for fld in ("tol_fun", "tol_x"):
        if not getattr(o, fld) >= 0:
            raise InputError(path, f"options.{fld}", f"must be >= 0, got {getattr(o, fld)}")
    if not 0 < o.accuracy < 1:
        raise InputError(path, "options.accuracy", f"must be in (0, 1), got {o.accuracy}")
    if o.scheme not in ("auto", "newmark", "rk3"):
        raise InputError(path, "options.scheme", f"must be auto, newmark or rk3, got {o.scheme!r}")
    if not 0 < o.newmark_step_s <= 0.01:
        raise InputError(path, "options.newmark_step_s", f"must be in (0, 0.01] s, got {o.newmark_step_s}")
    if not 0 <= o.newmark_search_step_s <= 0.01:
        raise InputError(path, "options.newmark_search_step_s",
                         f"must be in [0, 0.01] s (0: newmark_step_s), got {o.newmark_search_step_s}")
    if o.step_s > 1.0 or o.polish_step_s > 1.0:
        raise InputError(path, "options.step_s" if o.step_s > 1.0 else "options.polish_step_s",
                         "an integration step above 1 s cannot resolve an isolated building")
    check_weights(path, "options.weights", o.weights)


def check_weights(file, field: str, weights: dict, known=None) -> None:
    """Channel weights: finite and >= 0, and (``known`` given) each naming a known channel."""
    for name, w in (weights or {}).items():
        if not (isinstance(w, (int, float)) and math.isfinite(w) and w >= 0):
            raise InputError(file, f"{field}.{name}", f"weight must be a finite number >= 0, got {w}")
        if known is not None and name not in known:
            listed = ", ".join(sorted(known))
            raise InputError(file, f"{field}.{name}", f"unknown channel {name!r} (channels: {listed})")


def check_release_parameters(spec_path, params, dataset) -> None:
    """A release amplitude (test.initial_displacement) is identified only for release
    tests: a free-vibration or ground-motion test has none, and the parameter would not
    change the objective."""
    kinds = {t.name: t.kind for t in dataset.tests}
    for p in params:
        if p.path == TEST_U0_PATH and kinds.get(p.test, "release") != "release":
            raise InputError(spec_path, f"parameter {p.name}.path",
                             f"{TEST_U0_PATH} is the release amplitude, but test {p.test!r} is a "
                             f"{kinds[p.test]} test (select release tests with --tests)")


def _check_schedule(path, o: IdentifyOptions):
    w = list(o.window_schedule_s)
    if not w:
        return
    fld = "options.window_schedule_s"
    if any(not (x > 0) for x in w) or any(b <= a for a, b in zip(w, w[1:])):
        raise InputError(path, fld, f"must be positive and increasing, got {w}")
    if o.fit_window_s > 0 and w[-1] >= o.fit_window_s:
        raise InputError(path, fld, f"windows must be shorter than fit_window_s = {o.fit_window_s} s, got {w}")
    if o.polish_iterations <= 0:
        raise InputError(path, fld, "the longer windows are refined by Levenberg–Marquardt: set polish_iterations > 0")


def _initial(value, p: ParameterSpec) -> float:
    if math.isfinite(value) and p.lower < value < p.upper:
        return float(value)
    return math.sqrt(p.lower * p.upper) if p.scale == "log" else 0.5 * (p.lower + p.upper)


def _backbone_of(p: Parameter, values) -> tuple:
    """(u_y m, u_B m, ω0², ω1², ω2² in 1/s²) of the device for parameter values (u_B = inf
    for BHM)."""
    def get(key, default=None):
        if key not in p.backbone or key == "range":
            return default
        kind, v = p.backbone[key]
        return float(values[v]) if kind == "index" else float(v)
    w2 = lambda f: (2 * math.pi * f) ** 2  # noqa: E731
    return (get("u_y"), get("u_B", math.inf), w2(get("f0")), w2(get("f1")), w2(get("f2", 0.0)))


def backbone_acceleration(u_m: float, bb: tuple) -> float:
    """g(u) of IdentifyOptions.release_coordinate, m/s², for bb = (u_y, u_B, ω0², ω1², ω2²)."""
    uy, uB, a0, a1, a2 = bb
    return a0 * min(u_m, uy) + a1 * max(min(u_m, uB) - uy, 0.0) + a2 * max(u_m - uB, 0.0)


def _inverse_backbone(g: float, bb: tuple) -> float:
    uy, uB, a0, a1, a2 = bb
    gy = a0 * uy
    if g <= gy:
        return g / a0
    gB = gy + a1 * (uB - uy) if math.isfinite(uB) else math.inf
    if g <= gB:
        return uy + (g - gy) / a1
    return uB + (g - gB) / a2


def unit_vector(params: typing.List[Parameter], values) -> np.ndarray:
    """The normalised search coordinates of parameter ``values`` (inverse of :func:`values_of`)."""
    x = [p.to_unit(v) for p, v in zip(params, values)]
    for j, p in enumerate(params):
        if p.backbone is not None:
            lo, hi = p.backbone["range"]
            x[j] = (backbone_acceleration(float(values[j]), _backbone_of(p, values)) - lo) / (hi - lo)
    return np.array(x)


def values_of(params: typing.List[Parameter], x) -> np.ndarray:
    """Parameter values of the normalised search coordinates ``x`` (each clipped to [0, 1]);
    a u0 under release_coordinate = force is the inverse of the backbone g at
    g_lo + x·(g_hi − g_lo) (IdentifyOptions.release_coordinate)."""
    v = np.array([p.from_unit(xi) for p, xi in zip(params, x)])
    for j, p in enumerate(params):
        if p.backbone is not None:
            lo, hi = p.backbone["range"]
            xj = min(max(float(x[j]), 0.0), 1.0)
            v[j] = min(max(_inverse_backbone(lo + xj * (hi - lo), _backbone_of(p, v)), p.lower), p.upper)
    return v
