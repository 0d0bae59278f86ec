"""Checks of command-line arguments, run before any work starts.

Every check raises :class:`drakeiso.errors.InputError` with the option as the field
(``--duration: must be a finite number > 0 s, got inf``), so the command exits with status 2
and one line.  Memory requests are estimated up front (:func:`check_simulation_memory`) and
refused when they cannot fit.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

from drakeiso.errors import InputError, excerpt, warn_implausible

MAX_WORKERS = 1024
"""Most worker processes a command accepts."""
MAX_OUTPUT_RATE_HZ = 1.0e5
"""Highest output rate accepted, Hz (accelerometers: 100..1000 Hz)."""
MAX_DURATION_S = 1.0e6
"""Longest simulated duration accepted, s (the memory estimate usually refuses far less)."""
RELEASE_PLAUSIBLE_YIELD_MULTIPLE = 20.0
"""A release amplitude beyond this many times the smallest yield displacement u_y of the
isolation system gets a warning (Solarino: 0.113 m = 8 u_y)."""
DENSE_BYTES_PER_STATE_STEP = 256
"""Memory of the dense output per continuous state and integrator step, bytes (Drake's
PiecewisePolynomial keeps four cubic coefficients per state and step plus per-segment
Polynomial objects; the 256 B estimate errs high)."""
OUTPUT_BYTES_PER_VALUE = 8 * 4
"""Memory per sampled output value, bytes (float64 in the result, the plots, the CSV text
and one temporary copy)."""
MEMORY_FRACTION = 0.5
"""Fraction of the machine's physical memory a single run may plan to use."""


def check_number(field: str, value, *, lower: float | None = None, upper: float | None = None,
                 lower_open: bool = False, unit: str = "", integer: bool = False):
    """``value`` (a float or int option) is finite and within [lower, upper] (``lower_open``:
    strictly above ``lower``); returns it."""
    u = f" {unit}" if unit else ""
    if value is None:
        return value
    if integer and (isinstance(value, bool) or not isinstance(value, int)):
        raise InputError(None, field, f"must be an integer, got {excerpt(value)}")
    ok = isinstance(value, (int, float)) and math.isfinite(value)
    if ok and lower is not None:
        ok = value > lower if lower_open else value >= lower
    if ok and upper is not None:
        ok = value <= upper
    if not ok:
        rng = []
        if lower is not None:
            rng.append(f"{'>' if lower_open else '>='} {lower:g}{u}")
        if upper is not None:
            rng.append(f"<= {upper:g}{u}")
        what = "an integer" if integer else "a finite number"
        raise InputError(None, field, f"must be {what}{' ' + ' and '.join(rng) if rng else ''}, "
                         f"got {excerpt(value)}")
    return value


def check_workers(field: str, value):
    """``--workers``: None (default) or an integer in [0, MAX_WORKERS]."""
    return check_number(field, value, lower=0, upper=MAX_WORKERS, integer=True)


def check_output_dir(field: str, path) -> Path:
    """``--out DIR``: refuse at once a path that is an existing file, or below one, or in a
    folder that cannot be written (the folder itself is created later)."""
    if path is None:
        return None
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(None, field, f"{excerpt(str(p))} is an existing file, not a folder")
    parent = p
    while not parent.exists():
        if parent.parent == parent:
            break
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise InputError(None, field, f"{excerpt(str(p))} lies below the file {excerpt(str(parent))}")
    if parent.exists() and not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(None, field, f"cannot write in {excerpt(str(parent))} (permission denied)")
    return p


def check_integrator(field: str, scheme: str) -> str:
    """A Drake integration scheme name, or drakeiso's ``newmark`` / ``auto`` (one line
    listing the valid set otherwise)."""
    from pydrake.systems.analysis import GetIntegrationSchemes

    valid = ["auto", "newmark"] + list(GetIntegrationSchemes())
    if scheme not in valid:
        raise InputError(None, field, f"unknown integrator {excerpt(scheme, 40)!r} (one of {', '.join(valid)})")
    return scheme


def check_vector(field: str, values) -> tuple:
    """Every entry of a parsed vector option is finite."""
    if not all(math.isfinite(v) for v in values):
        raise InputError(None, field, f"entries must be finite numbers, got {excerpt(list(values))}")
    return tuple(values)


def physical_memory_bytes() -> float:
    """Physical memory of the machine, bytes (inf when it cannot be read)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def estimated_states(model) -> int:
    """An upper estimate of the continuous states of a building diagram: positions and
    velocities of six DOFs per floor, six states per bearing, four energy states."""
    return 12 * len(model.floors) + 6 * len(model.bearings) + 4


def simulation_memory_bytes(model, duration_s: float, output_dt_s: float, max_step_s: float) -> float:
    """Estimated peak memory of one run, bytes: the dense output (at least
    duration/max_step steps, DENSE_BYTES_PER_STATE_STEP per state and step) plus the
    sampled outputs (duration/output_dt + 1 samples of states, sensors and energies,
    OUTPUT_BYTES_PER_VALUE each)."""
    n_states = estimated_states(model)
    steps = duration_s / max_step_s
    samples = duration_s / output_dt_s + 1
    columns = 2 * n_states + len(model.sensors) + 8
    return steps * n_states * DENSE_BYTES_PER_STATE_STEP + samples * columns * OUTPUT_BYTES_PER_VALUE


def check_simulation_memory(field: str, model, duration_s: float, output_dt_s: float,
                            max_step_s: float, budget_bytes: float | None = None) -> float:
    """Refuse a run whose estimated memory exceeds MEMORY_FRACTION of physical memory (or
    ``budget_bytes``); returns the estimate, bytes."""
    need = simulation_memory_bytes(model, duration_s, output_dt_s, max_step_s)
    budget = MEMORY_FRACTION * physical_memory_bytes() if budget_bytes is None else budget_bytes
    if need > budget:
        raise InputError(None, field, f"the run would need about {need / 1e9:.3g} GB of memory "
                         f"({duration_s:g} s at {1 / output_dt_s:g} Hz output, >= {duration_s / max_step_s:.3g} "
                         f"integrator steps); at most {budget / 1e9:.3g} GB are available: shorten "
                         "--duration or lower --output-rate")
    return need


def smallest_yield_displacement_m(model) -> float | None:
    """The smallest yield/breakpoint displacement u_y of the isolation system's hysteresis
    laws, m (None without one)."""
    u = [b.hysteresis.u_y for b in model.bearings if b.hysteresis is not None and b.hysteresis.u_y > 0]
    return min(u) if u else None


def check_release_plausible(field: str, model, release_m: float) -> None:
    """A warning (not an error) for a release beyond RELEASE_PLAUSIBLE_YIELD_MULTIPLE times
    the smallest yield displacement, and for a release beyond an FPS radius."""
    uy = smallest_yield_displacement_m(model)
    if uy and abs(release_m) > RELEASE_PLAUSIBLE_YIELD_MULTIPLE * uy:
        warn_implausible(None, field, f"release {release_m:g} m is {abs(release_m) / uy:.0f} times the yield "
                         f"displacement u_y = {uy:g} m (release tests: up to ~10 u_y)")
    radii = [b.fps.radius_m for b in model.bearings if b.fps is not None]
    if radii and abs(release_m) > 0.3 * min(radii):
        warn_implausible(None, field, f"release {release_m:g} m is more than 0.3 R of the FPS radius "
                         f"{min(radii):g} m (sliders travel ~0.1-0.2 R)")


def check_simulate_args(args) -> None:
    """Every option of ``drakeiso simulate`` that needs no model: ranges and finiteness,
    the integrator and the output folder."""
    check_number("--duration", args.duration, lower=0, lower_open=True, upper=MAX_DURATION_S, unit="s")
    check_number("--output-rate", args.output_rate, lower=0, lower_open=True, upper=MAX_OUTPUT_RATE_HZ, unit="Hz")
    check_number("--accuracy", args.accuracy, lower=0, lower_open=True, upper=1.0)
    check_number("--scale", args.scale)
    check_number("--vertical-scale", args.vertical_scale)
    check_number("--release", args.release, unit="m")
    if getattr(args, "lambda_k", None) is not None:
        check_number("--lambda-k", args.lambda_k, lower=0, lower_open=True)
    if getattr(args, "lambda_c", None) is not None:
        check_number("--lambda-c", args.lambda_c, lower=0, unit="s")
    check_integrator("--integrator", args.integrator)
    check_output_dir("--out", args.out)


def check_modes_args(args) -> None:
    """Options of ``drakeiso modes``."""
    if args.lambda_k is not None:
        check_number("--lambda-k", args.lambda_k, lower=0, lower_open=True)
    if args.lambda_c is not None:
        check_number("--lambda-c", args.lambda_c, lower=0, unit="s")
