"""Rigid base motion from the base-floor accelerometers (Section 4 of seed 000).

Each base accelerometer i (plan point p_i, plan unit direction d_i) measures the absolute
acceleration of its point along d_i.  For a rigid base slab with small rotations,

    a_i = d_x·(a_x − α·r_y) + d_y·(a_y + α·r_x),   r = p_i − c   (c: base centre of mass),

so three well-placed sensors give [a_x, a_y, α] (m/s², m/s², rad/s²) at the centre of mass.
As in the paper (which used the 4 combinations of 3 of its 4 base transducers), every
well-conditioned combination of three sensors is solved and the solutions averaged; the
spread between combinations is a check on the rigid-slab hypothesis and on the sensors.

:func:`integrate_acceleration` gives velocity and displacement (Figs. 9, 10 of seed 000).
"""
from __future__ import annotations

import dataclasses as dc
import itertools

import numpy as np
import scipy.signal

from drakeiso.io.model_file import BuildingModel

PLAN = ("x", "y", "rz")


@dc.dataclass
class BaseMotion:
    """Rigid base motion at the base centre of mass.

    Attributes:
        time_s: (n,) s.
        components: names of the columns of ``acceleration`` (subset of x, y, rz in that
            order: the DOFs the model has).
        acceleration: (n, nd) m/s² (x, y) and rad/s² (rz).
        full_acceleration: (n, 3) the solved [a_x, a_y, α] (all three plan components).
        combinations: the sensor-name triples that were used.
        per_combination: (n_comb, n, 3) the solution of each combination.
        spread: (n, 3) standard deviation across combinations (0 with one combination).
        condition_numbers: condition number of each used combination (rotation column
            scaled by the mean sensor arm, so it is dimensionless).
    """

    time_s: np.ndarray
    components: list
    acceleration: np.ndarray
    full_acceleration: np.ndarray
    combinations: list
    per_combination: np.ndarray
    spread: np.ndarray
    condition_numbers: list

    def relative_spread(self) -> np.ndarray:
        """(3,) peak spread / peak |mean| per plan component (-)."""
        peak = np.max(np.abs(self.full_acceleration), axis=0)
        return np.max(self.spread, axis=0) / np.where(peak > 0, peak, 1.0)


def sensor_row(position_m, direction, com_m) -> np.ndarray:
    """Row [d_x, d_y, d_x·(−r_y) + d_y·r_x] mapping [a_x, a_y, α] to the reading (m/s²)."""
    d = np.asarray(direction, float)[:2]
    r = np.asarray(position_m, float) - np.asarray(com_m, float)
    return np.array([d[0], d[1], -d[0] * r[1] + d[1] * r[0]])


def base_sensor_names(model: BuildingModel, floor: int = 0) -> list:
    """Names of the horizontal accelerometers on ``floor`` (default: the base slab)."""
    return [s.name for s in model.sensors
            if s.floor == floor and np.linalg.norm(s.direction[:2]) > 1e-9]


def rigid_base_motion(model: BuildingModel, time_s, channel_names, accelerations_m_s2,
                      sensors=None, max_condition: float = 100.0, floor: int = 0) -> BaseMotion:
    """Least-squares rigid motion of ``floor`` at its centre of mass from its accelerometers.

    Args:
        model: the building (sensor positions/directions, floor centre of mass).
        time_s: (n,) s.
        channel_names: names of the columns of ``accelerations_m_s2``.
        accelerations_m_s2: (n, n_channels) measured absolute accelerations, m/s².
        sensors: names of the sensors to use (default: every horizontal sensor on the floor).
        max_condition: combinations whose (scaled) 3×3 matrix has a larger condition number
            are skipped (e.g. three parallel sensors, or two collinear ones).
    Raises:
        ValueError: fewer than three sensors, or no well-conditioned combination.
    """
    names = base_sensor_names(model, floor) if sensors is None else list(sensors)
    channel_names = list(channel_names)
    a = np.asarray(accelerations_m_s2, float)
    missing = [s for s in names if s not in channel_names]
    if missing:
        raise ValueError(f"base sensors {missing} are not among the channels {channel_names}")
    by_name = {s.name: s for s in model.sensors}
    com = model.floors[floor].com_m
    rows = np.array([sensor_row(by_name[s].position_m, by_name[s].direction, com) for s in names])
    if len(names) < 3:
        raise ValueError(f"need at least 3 horizontal sensors on floor {floor}, got {names}")
    arms = np.array([np.linalg.norm(by_name[s].position_m - com) for s in names])
    L = max(float(np.mean(arms)), 1e-3)
    scale = np.array([1.0, 1.0, 1.0 / L])
    data = a[:, [channel_names.index(s) for s in names]]
    sols, used, conds = [], [], []
    for comb in itertools.combinations(range(len(names)), 3):
        A = rows[list(comb)] * scale  # columns: a_x, a_y, α·L
        cond = np.linalg.cond(A)
        if not np.isfinite(cond) or cond > max_condition:
            continue
        sols.append(np.linalg.solve(A, data[:, list(comb)].T).T * scale)
        used.append(tuple(names[i] for i in comb))
        conds.append(float(cond))
    if not sols:
        raise ValueError(f"no well-conditioned combination of three sensors among {names}")
    per = np.array(sols)
    mean = per.mean(axis=0)
    spread = per.std(axis=0)
    comps = [d for d in PLAN if d in model.dofs]
    acc = mean[:, [PLAN.index(d) for d in comps]]
    return BaseMotion(np.asarray(time_s, float), comps, acc, mean, used, per, spread, conds)


def base_motion_from_test(model: BuildingModel, test, **kw) -> BaseMotion:
    """:func:`rigid_base_motion` for a :class:`drakeiso.io.dataset.TestData`."""
    return rigid_base_motion(model, test.time_s, test.channel_names, test.accelerations_m_s2, **kw)


def highpass(t, x, highpass_hz: float, order: int = 4, axis: int = 0) -> np.ndarray:
    """Zero-phase Butterworth high-pass (``sosfiltfilt``, odd padding) of x along ``axis``."""
    t = np.asarray(t, float)
    fs = (len(t) - 1) / (t[-1] - t[0])
    if highpass_hz <= 0:
        return np.asarray(x, float)
    sos = scipy.signal.butter(order, highpass_hz, btype="highpass", fs=fs, output="sos")
    return scipy.signal.sosfiltfilt(sos, np.asarray(x, float), axis=axis)


def _cumtrapz(t, y):
    out = np.zeros_like(y)
    dt = np.diff(t).reshape((-1,) + (1,) * (y.ndim - 1))
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * dt, axis=0)
    return out


def integrate_acceleration(t, a, highpass_hz: float = 0.05, order: int = 4,
                           v0: float = 0.0, u0: float = 0.0):
    """Velocity and displacement from an acceleration record (Section 7 of seed 000).

    Procedure (applied column-wise; a may be (n,) or (n, k)):
      1. baseline correction: the mean of a is removed;
      2. trapezoidal integration a → v (starting at v0), then the zero-phase Butterworth
         high-pass of order ``order`` and cut-off ``highpass_hz`` (Hz) on v;
      3. trapezoidal integration v → u (starting at u0), then the same high-pass on u.
    The high-pass removes the drift that offsets and noise integrate into (content below
    ~``highpass_hz`` is lost: compare with other signals filtered by :func:`highpass`).
    With ``highpass_hz = 0`` no correction is made and the plain integrals (exact for a first-order-hold record up to
    the trapezoidal rule) are returned.  Units: a in m/s² (rad/s²), v in m/s, u in m.

    Returns:
        (v, u) with the shape of a.
    """
    t = np.asarray(t, float)
    a = np.asarray(a, float)
    if highpass_hz > 0:
        a = a - a.mean(axis=0)
        v = highpass(t, _cumtrapz(t, a), highpass_hz, order) + v0
        u = highpass(t, _cumtrapz(t, v), highpass_hz, order) + u0
    else:
        v = _cumtrapz(t, a) + v0
        u = _cumtrapz(t, v) + u0
    return v, u
