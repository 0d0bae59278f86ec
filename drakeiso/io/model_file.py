"""The building model file: a YAML document (schema below) plus a stiffness CSV.

Loaded with :func:`pydrake.common.yaml.yaml_load_typed`, so unknown fields are errors.
All numbers are SI: kg, m, s, N, rad.  Every dataclass field documents its unit.

A minimal file::

    name: example
    floors:
      - {name: base, mass_kg: 4.0e5, rotational_inertia_kg_m2: 3.0e7}
      - {name: roof, mass_kg: 3.0e5, rotational_inertia_kg_m2: 2.0e7, elevation_m: 3.2}
    superstructure:
      model: flexible
      stiffness_file: stiffness.csv
      dofs: [x, rz]
      lambda_k: 1.0
      lambda_c: 0.0
    isolation:
      lumped:
        hysteresis: {model: THM, u_y_m: 0.014, u_B_m: 0.080, f0_Hz: 0.54, f1_Hz: 0.416, f2_Hz: 0.323}
        friction: {model: CCFM, u_d0_m: 0.0032}
    sensors:
      - {name: A1, floor: base, position_m: [10.0, 5.0], direction: [1, 0]}

:func:`load_model` validates the document and returns a :class:`BuildingModel` with numpy
arrays ready for :mod:`drakeiso.diagram`.
"""


import dataclasses as dc
import math
import os
import typing
from pathlib import Path

import numpy as np
from drakeiso.errors import InputError, excerpt, warn_implausible
from drakeiso.io.typed_yaml import check_unique_name, load_typed_yaml

PLAN_DOFS = ("x", "y", "rz")
STICK_STIFFNESS_FACTOR = 1e3
"""Default stick stiffness of sliders relative to k0: the base creeps by at most F_f/k_s
(Solarino: u_d0/1000 = 3 µm) while stuck, and the stick mode stays ~30x faster than the
isolation mode (stiffer only costs integrator steps)."""
ALL_DOFS = ("x", "y", "z", "rx", "ry", "rz")


# ----------------------------------------------------------------------------------------
# Schema (what the YAML holds)
# ----------------------------------------------------------------------------------------
@dc.dataclass
class FloorSpec:
    """One rigid floor diaphragm. The first floor listed is the base slab on the isolators."""

    name: str = ""
    mass_kg: float = 0.0
    """Translational mass, kg (Table 2 of Oliveto et al. (2017) gives kN·s²/m = 10³ kg)."""
    rotational_inertia_kg_m2: float = 0.0
    """Mass moment of inertia about the vertical axis through the centre of mass, kg·m²."""
    rocking_inertia_kg_m2: typing.List[float] = dc.field(default_factory=list)
    """Optional [I_xx, I_yy] about horizontal axes through the centre of mass, kg·m².
    Only used when the base gets rocking freedom (FPS).  Default: I_z/2 each (thin slab)."""
    center_of_mass_m: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    """Plan position [x, y] of the centre of mass in building coordinates, m."""
    elevation_m: float = 0.0
    """Height of the floor's centre of mass above the isolation plane, m."""


@dc.dataclass
class SuperstructureSpec:
    """Condensed superstructure: u are floor centre-of-mass DOFs (Eq. 7 of Oliveto et al. 2017).

    Force on the floors: ``f = -λk·K·u - λc·λk·K·u̇`` (Eq. 7: C = λc·λk·K)."""

    model: str = "flexible"
    """``flexible`` (one body per floor, condensed stiffness) or ``rigid`` (all floors one
    rigid body: the stage-1 model of Oliveto et al. 2017)."""
    stiffness_file: str = ""
    """CSV (relative to the YAML) with the free-free condensed stiffness matrix in SI
    (N/m, N/rad, N·m/rad), no header, ordered as ``dof_order`` says."""
    dofs: typing.List[str] = dc.field(default_factory=lambda: ["x", "y", "rz"])
    """Plan DOFs per floor, a subset of [x, y, rz] (Solarino: [x, rz])."""
    dof_order: str = "dof_major"
    """``dof_major``: [x0..xn, rz0..rzn] (Table 3); ``floor_major``: [x0, rz0, x1, rz1, ...]."""
    lambda_k: float = 1.0
    """Stiffness multiplier λk (dimensionless)."""
    lambda_c: float = 0.0
    """Stiffness-proportional damping coefficient λc, s."""
    damping_convention: str = "table4"
    """How λc enters C.  ``table4`` (default): C = λc·λk·(λk·K), the reading under which the
    paper's ζ_n = λc·λk·ω_n/2 and its Table 4 hold.  ``eq7``: C = λc·λk·K as Eq. 7 is printed,
    which gives ζ_n = λc·ω_n/2 instead (3x the Table 4 values).  See drakeiso.superstructure."""


@dc.dataclass
class HysteresisSpec:
    """Rubber bearing hysteresis.

    ``linear``: elastic spring k0.  ``BHM``: slopes k0, k1, breakpoint u_y.  ``THM``: slopes k0, k1, k2, breakpoints u_y, u_B.
    ``bouc_wen``: smooth; initial stiffness k0, post-yield ratio alpha, yield u_y, beta, gamma, n.
    Stiffnesses either directly (k*_N_per_m) or, for the lumped device of Table 1, as
    frequencies of the total mass M: k_i = M·(2π f_i)²."""

    model: str = "THM"
    k0_N_per_m: float = 0.0
    k1_N_per_m: float = 0.0
    k2_N_per_m: float = 0.0
    f0_Hz: float = 0.0
    f1_Hz: float = 0.0
    f2_Hz: float = 0.0
    u_y_m: float = 0.0
    """First breakpoint (yield) displacement, m."""
    u_B_m: float = 0.0
    """Second breakpoint displacement (THM only), m."""
    alpha: float = 0.0
    """Bouc–Wen post-yield stiffness ratio (dimensionless)."""
    beta: float = 0.5
    """Bouc–Wen shape parameter (dimensionless)."""
    gamma: float = 0.5
    """Bouc–Wen shape parameter (dimensionless)."""
    n: float = 2.0
    """Bouc–Wen sharpness exponent (dimensionless)."""


@dc.dataclass
class FrictionSpec:
    """Slider friction.  ``CCFM``: F_f = F0.  ``LCFM``: F_f = F0 + k_r·|u|.  ``none``: a
    frictionless slider (F_f = 0 N; every force, slope and length field left at 0), the same
    as ``CCFM`` with ``friction_force_N: 0``: it carries no plan force.

    Either give forces (friction_force_N, slope_N_per_m) or, for the lumped device of
    Table 1, u_d0_m and r_d0 relative to k0 of the hysteresis: F_f = k0·(u_d0 + r_d0·|u|).
    ``velocity``: optional μ(v) shape F_f·[1 − (1 − slow_to_fast)·exp(−|v|/v_ref)]."""

    model: str = "CCFM"
    friction_force_N: float = 0.0
    slope_N_per_m: float = 0.0
    u_d0_m: float = 0.0
    r_d0: float = 0.0
    slow_to_fast: float = 1.0
    """Ratio μ_slow/μ_fast of velocity-dependent friction (1 = no velocity dependence)."""
    velocity_scale_m_s: float = 0.05
    """Velocity scale v_ref of the velocity dependence, m/s."""
    stick_stiffness_N_per_m: float = 0.0
    """Stiffness of the regularised stick branch, N/m.  0: 1e3·(k0 of the same bearing or
    device), or 1e3·F0/(0.1 m) without one (1e3·k_r when F0 = 0, and
    FRICTIONLESS_STICK_STIFFNESS_N_PER_M for a frictionless slider, whose force is 0 for any
    stick stiffness); see drakeiso.bearings.friction."""


@dc.dataclass
class FPSSpec:
    """Frictional pendulum bearing (Almazán & De la Llera 2002).  Used by drakeiso.bearings.fps."""

    radius_m: float = 0.0
    """Radius R of the spherical sliding surface (Eq. 5a), m."""
    mu: float = 0.0
    """Friction coefficient μ_fast (Eq. 15), dimensionless."""
    mu_slow: float = -1.0
    """Friction coefficient at zero velocity (−1: same as mu)."""
    velocity_scale_m_s: float = 0.05
    """v_ref of μ(v) = μ_fast − (μ_fast − μ_slow)·exp(−|v|/v_ref), m/s."""
    model: str = "LDM"
    """``LDM`` (spherical surface) or ``SDM`` (plane plus spring N/R)."""
    placement: str = "downward"
    """``downward`` (dish on the ground) or ``upward`` (dish on the structure)."""
    normal_stiffness_N_per_m: float = 0.0
    """Compliant normal law stiffness, N/m (0: 2e4·W_total/(R·n_bearings))."""
    normal_damping_ratio: float = 1.0
    """Damping of the normal law as a ratio of critical for the bearing's vertical mode."""
    stick_stiffness_N_per_m: float = 0.0
    """Tangential stick-spring stiffness, N/m (0: the normal stiffness)."""
    reversal: str = "coulomb"
    """What happens when the slip velocity reaches zero.  ``coulomb``: Coulomb's law with
    stick–slip, decided from the system's acceleration (the friction flips at once unless
    the static friction holds the slider; drakeiso.bearings.fps, FPSBearings._reversals).
    ``elastoplastic``: the slider always sticks first and the stick spring k_s carries the
    friction through zero (an elastic–perfectly-plastic element, as OpenSees's friction
    models and drakeiso.validation.peers' scipy peer; it flips over ~π/ω_s, 7 ms at the defaults)."""


@dc.dataclass
class TFPSpec:
    """Triple friction pendulum bearing (Fenz & Constantinou's series model), used by
    drakeiso.bearings.tfp.  Surfaces 1 (bottom outer), 2, 3 (inner slider), 4 (top outer)."""

    effective_radii_m: typing.List[float] = dc.field(default_factory=list)
    """[L1, L2, L3, L4], L_i = R_i − h_i (radius of curvature less the slider's height), m;
    L1 > L2 and L4 > L3."""
    mu: typing.List[float] = dc.field(default_factory=list)
    """[μ1, μ2, μ3, μ4] friction coefficients; μ2, μ3 ≤ μ1, μ4 (the inner surfaces slide first)."""
    displacement_capacity_m: typing.List[float] = dc.field(default_factory=list)
    """[d1, d2, d3, d4] displacement across each surface at its restrainer, along the
    effective radius (d_nominal·L_i/R_i), m."""
    weight_N: float = 0.0
    """Vertical load W, N (0: the bearing's share of the building's weight)."""
    yield_displacement_m: float = 5.0e-4
    """u_y of the elastic regularisation k_e = max(min μ, 0.01)·W/u_y, m."""


@dc.dataclass
class BearingSpec:
    """One bearing at a plan position under the base slab."""

    name: str = ""
    position_m: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    """Plan position [x, y] in building coordinates, m."""
    hysteresis: typing.Optional[HysteresisSpec] = None
    friction: typing.Optional[FrictionSpec] = None
    viscous_N_s_per_m: float = 0.0
    """Linear viscous damping coefficient, N·s/m."""
    fps: typing.Optional[FPSSpec] = None
    tfp: typing.Optional[TFPSpec] = None
    group: str = ""
    """Name of the group of like bearings this one belongs to (e.g. ``HDRB``, ``slider``);
    the diagnosis fits one coefficient per group (docs/diagnosis.md).  Empty: the name of
    its law, :func:`default_bearing_group` (``hysteresis:THM``, ``friction``, ``fps``, …), so
    bearings of one law group together."""


@dc.dataclass
class LumpedDeviceSpec:
    """One device at the base centre of mass standing for the whole isolation system
    (Table 1 of Oliveto et al. 2017); stiffnesses from frequencies of the total mass."""

    hysteresis: typing.Optional[HysteresisSpec] = None
    friction: typing.Optional[FrictionSpec] = None
    viscous_damping_ratio: float = 0.0
    """Linear viscous damping as a ratio of critical for k0 (dimensionless)."""
    torsional_radius_m: float = 0.0
    """0 (default): one device at the base centre of mass, no torsional stiffness (the SDOF
    model of Oliveto et al. 2017).  ρ > 0: the device is split into four equal quarters at
    (±ρ/√2, ±ρ/√2) from the centre of mass, so it keeps its translational law and gains the
    torsional stiffness k·ρ² of a bearing layout with polar radius of gyration ρ (m)."""
    eccentricity_m: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    """Plan offset [e_x, e_y] of the device's centre of stiffness (and of its friction) from
    the centre of mass it acts at, m (default: none).  With e_y ≠ 0 a release along x twists
    the building (torsion through stiffness eccentricity); reading ours, not the paper's."""


@dc.dataclass
class IsolationSpec:
    """Either ``lumped`` or a list of ``bearings`` (not both)."""

    lumped: typing.Optional[LumpedDeviceSpec] = None
    bearings: typing.List[BearingSpec] = dc.field(default_factory=list)


@dc.dataclass
class SensorSpec:
    """A uniaxial accelerometer measuring absolute acceleration, m/s²."""

    name: str = ""
    floor: str = ""
    position_m: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    """Plan position [x, y] in building coordinates, m."""
    direction: typing.List[float] = dc.field(default_factory=lambda: [1.0, 0.0])
    """Plan direction of the sensitive axis (normalised on load); 3 entries for vertical."""


@dc.dataclass
class ModelSpec:
    """Root of the model YAML."""

    name: str = ""
    floors: typing.List[FloorSpec] = dc.field(default_factory=list)
    superstructure: SuperstructureSpec = dc.field(default_factory=SuperstructureSpec)
    isolation: IsolationSpec = dc.field(default_factory=IsolationSpec)
    sensors: typing.List[SensorSpec] = dc.field(default_factory=list)
    ignored_channels: typing.List[str] = dc.field(default_factory=list)
    """Dataset columns that are allowed but not modelled."""
    gravity_m_s2: float = 9.81


# ----------------------------------------------------------------------------------------
# Validated model (what the code uses)
# ----------------------------------------------------------------------------------------
@dc.dataclass
class Floor:
    name: str
    mass_kg: float
    inertia_z_kg_m2: float
    inertia_xy_kg_m2: np.ndarray  # (2,)
    com_m: np.ndarray  # (2,) plan
    elevation_m: float


@dc.dataclass
class Sensor:
    name: str
    floor: int
    position_m: np.ndarray  # (2,)
    direction: np.ndarray  # (3,) unit vector in world


@dc.dataclass
class Hysteresis:
    """Resolved rubber-bearing law, stiffnesses in N/m."""

    model: str  # BHM | THM | bouc_wen
    k0: float
    k1: float = 0.0
    k2: float = 0.0
    u_y: float = 0.0
    u_B: float = 0.0
    alpha: float = 0.0
    beta: float = 0.5
    gamma: float = 0.5
    n: float = 2.0


@dc.dataclass
class Friction:
    """Resolved slider friction: F_f(u, v) = (F0 + k_r·|u|)·φ(v), N."""

    model: str  # CCFM | LCFM
    F0_N: float
    k_r_N_per_m: float
    k_stick_N_per_m: float
    slow_to_fast: float = 1.0
    v_ref_m_s: float = 0.05


@dc.dataclass
class Bearing:
    name: str
    position_m: np.ndarray  # (2,) plan, building coordinates
    hysteresis: typing.Optional[Hysteresis]
    friction: typing.Optional[Friction]
    viscous_N_s_per_m: float
    fps: typing.Optional[FPSSpec]
    lumped: bool = False
    """Part of the lumped device: it acts at the centre of mass of the base BODY (the base
    floor, or the whole building when the superstructure is rigid), offset by
    ``position_m − floors[0].com_m``."""
    tfp: typing.Optional[TFPSpec] = None
    group: str = ""
    """Group of like bearings (BearingSpec.group, or the law's default; ``lumped`` for
    the lumped device)."""


@dc.dataclass
class BuildingModel:
    """A validated building: floors, condensed stiffness over ``dofs``, bearings, sensors."""

    name: str
    source: str
    floors: typing.List[Floor]
    dofs: typing.List[str]
    K: np.ndarray  # floor-major (n_floors*len(dofs))², SI
    lambda_k: float
    lambda_c: float
    damping_convention: str
    rigid: bool
    bearings: typing.List[Bearing]
    sensors: typing.List[Sensor]
    ignored_channels: typing.List[str]
    gravity_m_s2: float

    @property
    def total_mass_kg(self) -> float:
        return float(sum(f.mass_kg for f in self.floors))

    @property
    def n_dof_per_floor(self) -> int:
        return len(self.dofs)

    def mass_matrix(self) -> np.ndarray:
        """Diagonal condensed mass matrix (floor-major, same order as K), kg and kg·m²."""
        diag = []
        for f in self.floors:
            for d in self.dofs:
                diag.append(f.inertia_z_kg_m2 if d == "rz" else f.mass_kg)
        return np.diag(diag)

    def sensor_names(self) -> typing.List[str]:
        return [s.name for s in self.sensors]

    def floor_index(self, name: str) -> int:
        for i, f in enumerate(self.floors):
            if f.name == name:
                return i
        raise KeyError(name)

    def damping_coefficient(self, lambda_k: float | None = None, lambda_c: float | None = None) -> float:
        """a such that C = a·K (K the unscaled file matrix), s.  See damping_convention."""
        lk = self.lambda_k if lambda_k is None else lambda_k
        lc = self.lambda_c if lambda_c is None else lambda_c
        return lc * lk * (lk if self.damping_convention == "table4" else 1.0)

    def with_changes(self, **kw) -> "BuildingModel":
        return dc.replace(self, **kw)


# ----------------------------------------------------------------------------------------
# Ranges: beyond the error bounds a value is nonsense (a typo or wrong units); beyond the
# plausibility bounds it is legal but far outside engineering practice (a logged warning).
# ----------------------------------------------------------------------------------------
MAX_FLOOR_MASS_KG = 1.0e10
"""Largest floor mass accepted, kg (the heaviest buildings weigh ~1e9 kg in all)."""
MAX_INERTIA_KG_M2 = 1.0e16
"""Largest floor rotational or rocking inertia accepted, kg·m² (1e10 kg at 1 km)."""
MAX_LENGTH_M = 1.0e4
"""Largest plan coordinate, elevation, radius or eccentricity accepted, m."""
MAX_DISPLACEMENT_M = 10.0
"""Largest bearing breakpoint or friction length (u_y, u_B, u_d0) accepted, m."""
MAX_STIFFNESS_N_PER_M = 1.0e15
"""Largest bearing stiffness (k0..k2, slopes, stick and normal stiffness) accepted, N/m."""
MAX_FORCE_N = 1.0e12
"""Largest friction force accepted, N (the weight of 1e11 kg)."""
MAX_DAMPING_N_S_PER_M = 1.0e13
"""Largest viscous coefficient accepted, N·s/m."""
MAX_FREQUENCY_HZ = 1.0e3
"""Largest device frequency f0..f2 accepted, Hz (isolation systems: 0.2..2 Hz)."""
MAX_SUPERSTRUCTURE_HZ = 1.0e4
"""Largest free-free frequency of the condensed superstructure accepted, Hz; above
PLAUSIBLE_SUPERSTRUCTURE_HZ a warning (buildings: 1..100 Hz; N/mm read as N/m gives 30x)."""
PLAUSIBLE_SUPERSTRUCTURE_HZ = 500.0
MAX_GRAVITY_M_S2 = 100.0
"""Largest gravitational acceleration accepted, m/s²."""
RIGID_MODE_TOL = 1.0e-6
"""Eigenvalue of the mass-normalised stiffness M^-1/2·K·M^-1/2, relative to the largest,
below which a mode counts as rigid-body (Solarino's Table 3, printed to 4-5 digits: 3.5e-8;
its first flexible mode: 1.6e-2)."""
FLEXIBLE_MODE_TOL = 1.0e-3
"""Relative eigenvalue (as RIGID_MODE_TOL) above which a mode certainly deforms the
superstructure; a mode between the two tolerances gives a warning."""


def _num(value) -> str:
    """A number (or list of numbers) as plain text for a message (no ``np.float64(...)``)."""
    return excerpt(value.tolist() if isinstance(value, np.ndarray) else value)


def _positive(file, field, value, upper: float = math.inf, unit: str = ""):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise InputError(file, field, f"must be a positive number, got {_num(value)}")
    if value > upper:
        raise InputError(file, field, f"{_num(value)} {unit} is implausibly large (at most {upper:g} {unit})")


def _nonneg(file, field, value, upper: float = math.inf, unit: str = ""):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise InputError(file, field, f"must be >= 0, got {_num(value)}")
    if value > upper:
        raise InputError(file, field, f"{_num(value)} {unit} is implausibly large (at most {upper:g} {unit})")


def _plan_point(file, field, value) -> np.ndarray:
    if len(value) != 2 or not all(math.isfinite(v) for v in value):
        raise InputError(file, field, f"must be a plan point [x, y] in m, got {_num(list(value))}")
    if max(abs(v) for v in value) > MAX_LENGTH_M:
        raise InputError(file, field, f"{_num(list(value))} m is implausibly far (at most {MAX_LENGTH_M:g} m)")
    return np.asarray(value, float)


def check_finite_fields(file, field: str, obj) -> None:
    """Every number in a spec dataclass tree (nested dataclasses, lists, dicts) is finite:
    NaN and ±inf are refused by name (``floors[2].mass_kg``), whatever the kind of spec."""
    if dc.is_dataclass(obj):
        for f in dc.fields(obj):
            check_finite_fields(file, f"{field}.{f.name}" if field else f.name, getattr(obj, f.name))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            check_finite_fields(file, f"{field}[{i}]", v)
    elif isinstance(obj, dict):
        for k, v in obj.items():
            check_finite_fields(file, f"{field}.{k}", v)
    elif isinstance(obj, float) and not math.isfinite(obj):
        raise InputError(file, field, f"must be a finite number, got {_num(obj)}")


def read_stiffness_csv(path: Path, file_for_errors, field) -> np.ndarray:
    """Read a square symmetric stiffness matrix (no header, comma separated), N/m, N/rad,
    N·m/rad.  Every entry must be a finite number (a bad entry is named by its row and
    column in the CSV); symmetry to 1e-6 of the largest entry."""
    if path.is_dir():
        raise InputError(file_for_errors, field, f"stiffness file is a directory: {path}")
    if not path.is_file():
        raise InputError(file_for_errors, field, f"stiffness file not found: {path}")
    rows = []
    try:
        with open(path, encoding="utf-8") as fh:
            for lineno, line in enumerate(fh, 1):
                s = line.split("#", 1)[0].strip()
                if not s:
                    continue
                cells = s.split(",")
                row = []
                for j, c in enumerate(cells, 1):
                    try:
                        v = float(c)
                    except ValueError:
                        raise InputError(path, f"row {len(rows) + 1}, column {j} (line {lineno})",
                                         f"non-numeric stiffness entry {excerpt(c.strip(), 40)!r}") from None
                    if not math.isfinite(v):
                        raise InputError(path, f"row {len(rows) + 1}, column {j} (line {lineno})",
                                         f"stiffness entry must be finite, got {excerpt(c.strip(), 40)}")
                    row.append(v)
                rows.append(row)
                if len(rows) > 10000:
                    raise InputError(path, field, "more than 10000 rows")
    except UnicodeDecodeError:
        raise InputError(path, field, "not UTF-8 text") from None
    if not rows:
        raise InputError(path, field, "stiffness matrix is empty")
    n = len(rows)
    if any(len(r) != n for r in rows):
        raise InputError(path, field, f"stiffness matrix is not square ({n} rows, row lengths "
                         f"{excerpt(sorted(set(len(r) for r in rows)))})")
    K = np.array(rows)
    scale = max(float(np.max(np.abs(K))), 1e-300)
    asym_m = np.abs(K - K.T) / scale
    asym = float(np.max(asym_m))
    if asym > 1e-6:
        i, j = np.unravel_index(int(np.argmax(asym_m)), K.shape)
        raise InputError(path, field, f"stiffness matrix is not symmetric (max |K-Kᵀ|/max|K| = {asym:.2e}, "
                         f"at row {i + 1}, column {j + 1})")
    return 0.5 * (K + K.T)


def check_stiffness(path, field, K: np.ndarray, mass_diag: np.ndarray, n_rigid: int) -> None:
    """The free-free condensed stiffness (floor-major, SI) must be positive semidefinite
    with exactly ``n_rigid`` rigid-body modes (one per plan DOF of the floors: a free-free
    K carries no force for a rigid motion of the whole superstructure, and every floor is
    connected).  Checked on the mass-normalised matrix M^-1/2·K·M^-1/2 (eigenvalues ω²,
    so translations and rotations are comparable), relative to its largest eigenvalue:
    below −RIGID_MODE_TOL not semidefinite; |λ| ≤ RIGID_MODE_TOL rigid-body.  Its highest
    frequency sqrt(λ_max)/2π must stay below MAX_SUPERSTRUCTURE_HZ."""
    n = K.shape[0]
    if not np.any(K):
        if n > n_rigid:
            raise InputError(path, field, f"the stiffness matrix is zero: the {n // n_rigid} floors are not "
                             "connected (a rigid superstructure needs no stiffness file)")
        return
    s = 1.0 / np.sqrt(mass_diag)
    scale = float(np.max(np.abs(K)))
    lam = np.linalg.eigvalsh((K / scale) * np.outer(s, s))
    top = float(np.max(np.abs(lam)))
    rel = lam / top
    if rel[0] < -RIGID_MODE_TOL:
        raise InputError(path, field, f"stiffness matrix is not positive semidefinite: eigenvalue "
                         f"{rel[0]:.3g} of the largest (mass-normalised); a stiffness stores energy for any motion")
    if float(np.max(lam)) <= 0:
        raise InputError(path, field, "stiffness matrix has no positive eigenvalue")
    n_zero = int(np.sum(np.abs(rel) <= RIGID_MODE_TOL))
    n_soft = int(np.sum(np.abs(rel) <= FLEXIBLE_MODE_TOL))
    if n_zero > n_rigid:
        raise InputError(path, field, f"stiffness matrix has {n_zero} zero-energy modes but the "
                         f"{n // n_rigid} floors with {n_rigid} plan DOFs each have {n_rigid} rigid-body modes: "
                         "some floor or DOF is not connected (a mechanism)")
    if n_soft < n_rigid:
        raise InputError(path, field, f"stiffness matrix has only {n_zero} zero-energy modes, but a free-free "
                         f"matrix over {n_rigid} plan DOFs per floor has {n_rigid} rigid-body modes (eigenvalues "
                         f"{', '.join(f'{v:.2g}' for v in rel[:n_rigid])} of the largest): it ties the building "
                         "to the ground, or its rows do not sum to zero for a rigid motion")
    if n_zero < n_rigid:
        warn_implausible(path, field, f"{n_rigid - n_zero} of the {n_rigid} rigid-body modes have eigenvalues "
                         f"{', '.join(f'{v:.2g}' for v in rel[:n_rigid])} of the largest: the matrix is "
                         "not exactly free-free (rounded entries?)")
    f_max = math.sqrt(top * scale) / (2 * math.pi)
    if f_max > MAX_SUPERSTRUCTURE_HZ:
        raise InputError(path, field, f"highest free-free frequency of the superstructure is {f_max:.3g} Hz "
                         f"(at most {MAX_SUPERSTRUCTURE_HZ:g} Hz): stiffness in N/m, N/rad, N·m/rad?")
    if f_max > PLAUSIBLE_SUPERSTRUCTURE_HZ:
        warn_implausible(path, field, f"highest free-free frequency of the superstructure is {f_max:.3g} Hz "
                         "(buildings: 1-100 Hz); is the stiffness in N/m?")


_HYSTERESIS_ALIASES = {"linear": "linear", "bhm": "BHM", "bilinear": "BHM", "thm": "THM", "trilinear": "THM",
                       "bouc_wen": "bouc_wen", "boucwen": "bouc_wen"}


def default_bearing_group(b) -> str:
    """The group of a bearing (BearingSpec or Bearing) without an explicit ``group``: the
    names of its laws joined by ``+`` — ``hysteresis:<model>`` (BHM, THM, linear,
    bouc_wen), ``friction``, ``viscous``, ``fps``, ``tfp`` — so like bearings group
    together (Solarino: ``hysteresis:THM`` for the HDRBs, ``friction`` for the sliders)."""
    parts = []
    if b.hysteresis is not None:
        m = b.hysteresis.model.strip()
        parts.append("hysteresis:" + _HYSTERESIS_ALIASES.get(m.lower(), m))
    if b.friction is not None:
        parts.append("friction")
    for name in ("viscous", "fps", "tfp"):
        law = getattr(b, "viscous_N_s_per_m" if name == "viscous" else name)
        if law is not None and law is not False and not (isinstance(law, (int, float)) and not law):
            parts.append(name)
    return "+".join(parts) or "none"


def bearing_groups(model) -> typing.Dict[str, typing.List[int]]:
    """{group: indices of its bearings} of a ModelSpec (its isolation.bearings; the
    explicit ``group`` or :func:`default_bearing_group`) or of a BuildingModel (the resolved
    groups), in order of first appearance."""
    bearings = model.isolation.bearings if isinstance(model, ModelSpec) else model.bearings
    out: typing.Dict[str, typing.List[int]] = {}
    for i, b in enumerate(bearings):
        out.setdefault(b.group.strip() or default_bearing_group(b), []).append(i)
    return out


def group_bearings(model, group: str, file, field: str) -> typing.List[int]:
    """Indices of the bearings of ``group`` in ``model`` (as :func:`bearing_groups`);
    an unknown group is an InputError naming ``file``, ``field`` and the known groups."""
    groups = bearing_groups(model)
    if group not in groups:
        raise InputError(file, field, f"unknown bearing group {excerpt(group)!r} (groups: "
                         f"{', '.join(groups) or 'none'})")
    return groups[group]


def _resolve_hysteresis(file, field, h: HysteresisSpec, M: float | None) -> Hysteresis:
    model = h.model.strip()
    aliases = _HYSTERESIS_ALIASES
    if model.lower() not in aliases:
        raise InputError(file, f"{field}.model", f"unknown hysteresis model {model!r} "
                         "(linear, BHM, THM, bouc_wen)")
    model = aliases[model.lower()]

    def k(i):
        kk = getattr(h, f"k{i}_N_per_m")
        ff = getattr(h, f"f{i}_Hz")
        if kk and ff:
            raise InputError(file, f"{field}.k{i}_N_per_m", f"give k{i}_N_per_m or f{i}_Hz, not both")
        if ff:
            if M is None:
                raise InputError(file, f"{field}.f{i}_Hz",
                                 "frequencies are only meaningful for the lumped device")
            _positive(file, f"{field}.f{i}_Hz", ff, MAX_FREQUENCY_HZ, "Hz")
            return M * (2 * math.pi * ff) ** 2
        _nonneg(file, f"{field}.k{i}_N_per_m", kk, MAX_STIFFNESS_N_PER_M, "N/m")
        return kk

    k0, k1, k2 = k(0), k(1), k(2)
    _positive(file, f"{field}.k0", k0)
    if model == "linear":
        return Hysteresis("linear", k0, k1=k0, k2=k0)
    if model == "bouc_wen":
        _check_bouc_wen(file, field, h)
        return Hysteresis("bouc_wen", k0, u_y=h.u_y_m, alpha=h.alpha, beta=h.beta,
                          gamma=h.gamma, n=h.n)
    _positive(file, f"{field}.u_y_m", h.u_y_m, MAX_DISPLACEMENT_M, "m")
    _nonneg(file, f"{field}.k1", k1)
    if not k1 < k0:
        raise InputError(file, f"{field}.k1", f"post-yield stiffness k1={k1:.6g} N/m must be "
                         f"below k0={k0:.6g} N/m")
    if model == "BHM":
        return Hysteresis("BHM", k0, k1=k1, u_y=h.u_y_m)
    _nonneg(file, f"{field}.k2", k2)
    if not k2 < k1:
        raise InputError(file, f"{field}.k2", f"third-branch stiffness k2={k2:.6g} N/m must be "
                         f"below k1={k1:.6g} N/m")
    _positive(file, f"{field}.u_B_m", h.u_B_m, MAX_DISPLACEMENT_M, "m")
    if not h.u_B_m > h.u_y_m:
        raise InputError(file, f"{field}.u_B_m", f"second breakpoint u_B={h.u_B_m} m must exceed "
                         f"u_y={h.u_y_m} m")
    return Hysteresis("THM", k0, k1=k1, k2=k2, u_y=h.u_y_m, u_B=h.u_B_m)


def _check_bouc_wen(file, field, h: HysteresisSpec) -> None:
    """Bouc–Wen admissibility (A = 1): the dissipated power
    (1 − α)·k0·|z|^n·(β·|z·ḋ| + γ·z·ḋ) is never negative iff β ≥ |γ|, and z stays bounded
    (|z| → (β + γ)^(−1/n) on loading) iff β + γ > 0; together β > 0, |γ| ≤ β.  n > 0
    (a warning outside [0.5, 20]); 0 ≤ α < 1; u_y > 0."""
    _positive(file, f"{field}.u_y_m", h.u_y_m, MAX_DISPLACEMENT_M, "m")
    if not 0 <= h.alpha < 1:
        raise InputError(file, f"{field}.alpha", f"must be in [0, 1), got {_num(h.alpha)}")
    _positive(file, f"{field}.n", h.n, 100.0, "")
    if not h.beta > 0:
        raise InputError(file, f"{field}.beta", f"must be > 0 (with |gamma| <= beta), got {_num(h.beta)}")
    if not abs(h.gamma) <= h.beta:
        raise InputError(file, f"{field}.gamma", f"|gamma| must not exceed beta = {_num(h.beta)} (else the "
                         f"loop generates energy), got {_num(h.gamma)}")
    if not 0.5 <= h.n <= 20:
        warn_implausible(file, f"{field}.n", f"Bouc–Wen exponent n = {_num(h.n)} is far outside practice (1..10)")


FRICTIONLESS_STICK_STIFFNESS_N_PER_M = 1.0
"""Stick stiffness given to a frictionless slider (F0 = k_r = 0), N/m: its force
k_s·min(|e|, F_f/k_s)·e/|e| is 0 for every k_s > 0, and a small one adds no fast mode."""


def resolve_friction(file, field, f: FrictionSpec, k0_ref: float | None) -> Friction:
    """The checked friction law of ``f`` (InputError naming ``file`` and ``field``
    otherwise), with u_d0/r_d0 turned into forces by ``k0_ref`` (N/m, the hysteresis k0 of
    the same bearing or device, or None) and the default stick stiffness resolved."""
    model = f.model.strip().upper()
    if model not in ("CCFM", "LCFM", "NONE"):
        raise InputError(file, f"{field}.model", f"unknown friction model {f.model!r} (CCFM, LCFM, none)")
    if model == "NONE":
        for name in ("friction_force_N", "slope_N_per_m", "u_d0_m", "r_d0"):
            if getattr(f, name):
                raise InputError(file, f"{field}.{name}", f"a frictionless slider (model: none) has no "
                                 f"{name}; give CCFM or LCFM, got {_num(getattr(f, name))}")
        model = "CCFM"
    if f.u_d0_m or f.r_d0:
        if f.friction_force_N or f.slope_N_per_m:
            raise InputError(file, field, "give u_d0_m/r_d0 or friction_force_N/slope_N_per_m, "
                             "not both")
        if k0_ref is None:
            raise InputError(file, f"{field}.u_d0_m", "u_d0_m/r_d0 need a hysteresis k0 in the "
                             "same device")
        F0, kr = k0_ref * f.u_d0_m, k0_ref * f.r_d0
    else:
        F0, kr = f.friction_force_N, f.slope_N_per_m
    _nonneg(file, f"{field}.u_d0_m", f.u_d0_m, MAX_DISPLACEMENT_M, "m")
    _nonneg(file, f"{field}.r_d0", f.r_d0, 1.0, "")
    _nonneg(file, f"{field}.friction_force_N", F0, MAX_FORCE_N, "N")
    _nonneg(file, f"{field}.slope_N_per_m", kr, MAX_STIFFNESS_N_PER_M, "N/m")
    if model == "CCFM" and kr:
        raise InputError(file, f"{field}.r_d0", "CCFM has no slope; use LCFM")
    if not 0 < f.slow_to_fast <= 1.5:
        raise InputError(file, f"{field}.slow_to_fast", f"must be in (0, 1.5], got {f.slow_to_fast}")
    _positive(file, f"{field}.velocity_scale_m_s", f.velocity_scale_m_s, 1e3, "m/s")
    _nonneg(file, f"{field}.stick_stiffness_N_per_m", f.stick_stiffness_N_per_m, MAX_STIFFNESS_N_PER_M, "N/m")
    ks = f.stick_stiffness_N_per_m
    if not ks:
        ks = STICK_STIFFNESS_FACTOR * (k0_ref if k0_ref else (F0 / 0.1 if F0 else kr))
        ks = ks or FRICTIONLESS_STICK_STIFFNESS_N_PER_M
    _positive(file, f"{field}.stick_stiffness_N_per_m", ks)
    return Friction(model, F0, kr, ks, f.slow_to_fast, f.velocity_scale_m_s)


def _scaled_law(law, factor):
    """A Hysteresis or Friction with its forces/stiffnesses scaled (displacements kept)."""
    if law is None:
        return None
    if isinstance(law, Hysteresis):
        return dc.replace(law, k0=law.k0 * factor, k1=law.k1 * factor, k2=law.k2 * factor)
    return dc.replace(law, F0_N=law.F0_N * factor, k_r_N_per_m=law.k_r_N_per_m * factor,
                      k_stick_N_per_m=law.k_stick_N_per_m * factor)


def _floor(file, fld, f: FloorSpec) -> Floor:
    """A checked floor: 0 < mass ≤ MAX_FLOOR_MASS_KG, 0 < inertias ≤ MAX_INERTIA_KG_M2,
    |elevation| and plan position ≤ MAX_LENGTH_M."""
    _positive(file, f"{fld}.mass_kg", f.mass_kg, MAX_FLOOR_MASS_KG, "kg")
    _positive(file, f"{fld}.rotational_inertia_kg_m2", f.rotational_inertia_kg_m2, MAX_INERTIA_KG_M2, "kg·m²")
    rock = f.rocking_inertia_kg_m2 or [f.rotational_inertia_kg_m2 / 2] * 2
    if len(rock) != 2:
        raise InputError(file, f"{fld}.rocking_inertia_kg_m2", "must be [I_xx, I_yy]")
    for v in rock:
        _positive(file, f"{fld}.rocking_inertia_kg_m2", v, MAX_INERTIA_KG_M2, "kg·m²")
    if not (math.isfinite(f.elevation_m) and abs(f.elevation_m) <= MAX_LENGTH_M):
        raise InputError(file, f"{fld}.elevation_m", f"must be a finite height within ±{MAX_LENGTH_M:g} m, "
                         f"got {_num(f.elevation_m)}")
    return Floor(f.name, f.mass_kg, f.rotational_inertia_kg_m2, np.asarray(rock, float),
                 _plan_point(file, f"{fld}.center_of_mass_m", f.center_of_mass_m), float(f.elevation_m))


def _check_fps_spec(file, fld, fps: FPSSpec) -> None:
    """FPS bearing fields: 0 < R ≤ MAX_LENGTH_M; 0 ≤ μ ≤ 2 (a warning above 0.3);
    μ_slow ≥ 0 or −1; known model, placement and reversal rule; stiffnesses ≥ 0."""
    _positive(file, f"{fld}.fps.radius_m", fps.radius_m, MAX_LENGTH_M, "m")
    if not 0 <= fps.mu <= 2:
        raise InputError(file, f"{fld}.fps.mu", f"friction coefficient must be in [0, 2], got {_num(fps.mu)}")
    if fps.mu > 0.3:
        warn_implausible(file, f"{fld}.fps.mu", f"friction coefficient {_num(fps.mu)} is far above "
                         "practice (0.02-0.15)")
    if fps.model not in ("LDM", "SDM"):
        raise InputError(file, f"{fld}.fps.model", f"must be LDM or SDM, got {excerpt(fps.model)!r}")
    if fps.placement not in ("downward", "upward"):
        raise InputError(file, f"{fld}.fps.placement", f"must be downward or upward, got {excerpt(fps.placement)!r}")
    if fps.reversal not in ("coulomb", "elastoplastic"):
        raise InputError(file, f"{fld}.fps.reversal", f"must be coulomb or elastoplastic, got {excerpt(fps.reversal)!r}")
    if fps.mu_slow != -1.0 and not 0 <= fps.mu_slow <= 2:
        raise InputError(file, f"{fld}.fps.mu_slow", f"must be in [0, 2] (or -1), got {_num(fps.mu_slow)}")
    _positive(file, f"{fld}.fps.velocity_scale_m_s", fps.velocity_scale_m_s, 1e3, "m/s")
    for name in ("normal_stiffness_N_per_m", "stick_stiffness_N_per_m"):
        _nonneg(file, f"{fld}.fps.{name}", getattr(fps, name), MAX_STIFFNESS_N_PER_M, "N/m")
    _nonneg(file, f"{fld}.fps.normal_damping_ratio", fps.normal_damping_ratio, 100.0, "")


def _check_tfp_spec(file, fld, t: TFPSpec) -> None:
    """TFP bearing fields: four effective radii in (0, MAX_LENGTH_M] with L1 > L2 and
    L4 > L3 (the series elements L1 − L2 and L4 − L3 need positive radii); four friction
    coefficients in [0, 2] with μ2, μ3 ≤ μ1, μ4 (the ordering the series model assumes);
    four capacities in (0, MAX_DISPLACEMENT_M]; W ≥ 0 N; u_y > 0 m."""
    f = f"{fld}.tfp"
    for name, upper, unit in (("effective_radii_m", MAX_LENGTH_M, "m"), ("mu", 2.0, ""),
                              ("displacement_capacity_m", MAX_DISPLACEMENT_M, "m")):
        v = getattr(t, name)
        if len(v) != 4:
            raise InputError(file, f"{f}.{name}", f"must have 4 entries (surfaces 1..4), got {_num(list(v))}")
        for j, x in enumerate(v):
            (_nonneg if name == "mu" else _positive)(file, f"{f}.{name}[{j}]", x, upper, unit)
    L, mu = t.effective_radii_m, t.mu
    if not (L[0] > L[1] and L[3] > L[2]):
        raise InputError(file, f"{f}.effective_radii_m", f"needs L1 > L2 and L4 > L3 (outer surfaces "
                         f"flatter than the inner slider's), got {_num(list(L))}")
    if max(mu[1], mu[2]) > min(mu[0], mu[3]):
        raise InputError(file, f"{f}.mu", f"needs mu2, mu3 <= mu1, mu4 (the inner surfaces slide "
                         f"first), got {_num(list(mu))}")
    _nonneg(file, f"{f}.weight_N", t.weight_N, MAX_FORCE_N, "N")
    _positive(file, f"{f}.yield_displacement_m", t.yield_displacement_m, MAX_DISPLACEMENT_M, "m")


def _check_fps_support(file, floors, dofs, rigid, bearings):
    """FPS bearings must carry the weight at rest: the static normal forces of a rigid base
    on equal vertical springs, N_i = a + b·x_i + c·y_i (ΣN = W, moments about the centre of
    mass zero; b only with rocking about y, i.e. dofs has x; c only with y), must be > 0."""
    idx = [i for i, b in enumerate(bearings) if b.fps is not None]
    if not idx:
        return
    m = np.array([f.mass_kg for f in floors])
    com = (m[:, None] * np.array([f.com_m for f in floors])).sum(0) / m.sum() if rigid else floors[0].com_m
    r = np.array([bearings[i].position_m for i in idx]) - com
    cols = [np.ones(len(idx))] + [r[:, j] for j, d in ((0, "x"), (1, "y")) if d in dofs]
    A = np.column_stack(cols)
    lhs = A.T @ A
    if np.linalg.matrix_rank(lhs) < lhs.shape[0]:
        raise InputError(file, f"isolation.bearings[{idx[0]}].position_m", "the FPS bearings cannot "
                         "carry the base against rocking (too few or collinear bearings)")
    rhs = np.zeros(len(cols))
    rhs[0] = 1.0
    share = A @ np.linalg.solve(lhs, rhs)  # N_i / W
    for k, i in enumerate(idx):
        if share[k] <= 1e-9:
            raise InputError(file, f"isolation.bearings[{i}].position_m",
                             f"FPS bearing {bearings[i].name!r} would carry N = {share[k]:.3g}·W <= 0 at "
                             "rest (tension): the bearings do not carry the weight (centre of mass "
                             "outside their support)")


def _bearing(file, i, b: BearingSpec, names: set) -> Bearing:
    """One resolved and checked bearing of isolation.bearings (index i)."""
    fld = f"isolation.bearings[{i}]"
    check_unique_name(file, fld, b.name or f"bearing{i}", names, "bearing")
    hyst = _resolve_hysteresis(file, f"{fld}.hysteresis", b.hysteresis, None) if b.hysteresis else None
    fric = resolve_friction(file, f"{fld}.friction", b.friction, hyst.k0 if hyst else None) \
        if b.friction else None
    _nonneg(file, f"{fld}.viscous_N_s_per_m", b.viscous_N_s_per_m, MAX_DAMPING_N_S_PER_M, "N·s/m")
    if b.fps is not None:
        _check_fps_spec(file, fld, b.fps)
    if b.tfp is not None:
        _check_tfp_spec(file, fld, b.tfp)
    if hyst is None and fric is None and not b.viscous_N_s_per_m and b.fps is None and b.tfp is None:
        raise InputError(file, fld, "bearing has no hysteresis, friction, viscous, fps or tfp law")
    return Bearing(b.name or f"bearing{i}", _plan_point(file, f"{fld}.position_m", b.position_m),
                   hyst, fric, b.viscous_N_s_per_m, b.fps, tfp=b.tfp,
                   group=b.group.strip() or default_bearing_group(b))


def load_model_spec(path: Path) -> ModelSpec:
    """The typed, unresolved model spec of a model YAML (schema checks only; resolve and
    validate it with :func:`model_from_spec`).  Raises InputError."""
    return load_typed_yaml(path, ModelSpec, "model file")


def load_model(path: str | os.PathLike) -> BuildingModel:
    """Load and validate a model YAML (and its stiffness CSV).  Raises InputError."""
    path = Path(path)
    spec = load_model_spec(path)
    return model_from_spec(spec, path)


def model_from_spec(spec: ModelSpec, path: Path) -> BuildingModel:
    file = str(path)
    check_finite_fields(file, "", spec)
    if not spec.floors:
        raise InputError(file, "floors", "at least one floor (the base slab) is required")
    floors = []
    names = set()
    for i, f in enumerate(spec.floors):
        fld = f"floors[{i}]"
        check_unique_name(file, fld, f.name, names, "floor")
        floors.append(_floor(file, fld, f))
    total_mass = sum(f.mass_kg for f in floors)

    ss = spec.superstructure
    if ss.model not in ("flexible", "rigid"):
        raise InputError(file, "superstructure.model", f"must be flexible or rigid, got {ss.model!r}")
    dofs = list(ss.dofs)
    if not dofs or any(d not in PLAN_DOFS for d in dofs) or len(set(dofs)) != len(dofs):
        raise InputError(file, "superstructure.dofs", f"must be distinct entries of {list(PLAN_DOFS)}, "
                         f"got {dofs}")
    dofs = [d for d in PLAN_DOFS if d in dofs]  # canonical order
    nf, nd = len(floors), len(dofs)
    if ss.stiffness_file:
        Kfile = read_stiffness_csv(path.parent / ss.stiffness_file, file, "superstructure.stiffness_file")
        if Kfile.shape[0] != nf * nd:
            raise InputError(path.parent / ss.stiffness_file, "superstructure.stiffness_file",
                             f"matrix is {Kfile.shape[0]}x{Kfile.shape[0]} but {nf} floors x "
                             f"{nd} dofs {dofs} need {nf * nd}x{nf * nd}")
        if ss.dof_order == "dof_major":
            perm = [d * nf + f for f in range(nf) for d in range(nd)]
            K = Kfile[np.ix_(perm, perm)]
        elif ss.dof_order == "floor_major":
            K = Kfile
        else:
            raise InputError(file, "superstructure.dof_order", "must be dof_major or floor_major")
    elif ss.model == "flexible" and nf > 1:
        raise InputError(file, "superstructure.stiffness_file", "a flexible superstructure with "
                         "more than one floor needs a stiffness file")
    else:
        K = np.zeros((nf * nd, nf * nd))
    if ss.stiffness_file and np.any(K) or (ss.stiffness_file and nf > 1):
        mass_diag = np.array([f.inertia_z_kg_m2 if d == "rz" else f.mass_kg for f in floors for d in dofs])
        check_stiffness(path.parent / ss.stiffness_file, "superstructure.stiffness_file", K, mass_diag, nd)
    _nonneg(file, "superstructure.lambda_c", ss.lambda_c, 100.0, "s")
    if ss.damping_convention not in ("table4", "eq7"):
        raise InputError(file, "superstructure.damping_convention", "must be table4 or eq7")
    _positive(file, "superstructure.lambda_k", ss.lambda_k, 1e6, "")

    iso = spec.isolation
    bearings: list[Bearing] = []
    if iso.lumped is not None and iso.bearings:
        raise InputError(file, "isolation", "give either lumped or bearings, not both")
    if iso.lumped is not None:
        L = iso.lumped
        # "one lumped device at the base centre of mass" (the base floor), plus an optional
        # stiffness eccentricity
        com = floors[0].com_m + _plan_point(file, "isolation.lumped.eccentricity_m", L.eccentricity_m)
        hyst = _resolve_hysteresis(file, "isolation.lumped.hysteresis", L.hysteresis, total_mass) \
            if L.hysteresis else None
        k0 = hyst.k0 if hyst else None
        fric = resolve_friction(file, "isolation.lumped.friction", L.friction, k0) if L.friction else None
        _nonneg(file, "isolation.lumped.viscous_damping_ratio", L.viscous_damping_ratio, 100.0, "")
        c = 2 * L.viscous_damping_ratio * math.sqrt(k0 * total_mass) if (k0 and L.viscous_damping_ratio) else 0.0
        _nonneg(file, "isolation.lumped.torsional_radius_m", L.torsional_radius_m, MAX_LENGTH_M, "m")
        if L.torsional_radius_m > 0:
            a = L.torsional_radius_m / math.sqrt(2)
            for j, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
                bearings.append(Bearing(f"lumped_q{j + 1}", com + a * np.array([sx, sy]),
                                        _scaled_law(hyst, 0.25), _scaled_law(fric, 0.25), c / 4, None, True,
                                        group="lumped"))
        else:
            bearings.append(Bearing("lumped", com, hyst, fric, c, None, True, group="lumped"))
    bearing_names = set()
    for i, b in enumerate(iso.bearings):
        try:
            bearings.append(_bearing(file, i, b, bearing_names))
        except InputError as e:  # the bearing's name alongside its index
            raise InputError(e.file, e.field, f"bearing {excerpt(b.name or f'bearing{i}')!r}: {e.problem}") from None
    if not bearings:
        raise InputError(file, "isolation", "no isolation system: give lumped or bearings")
    _check_fps_support(file, floors, dofs, ss.model == "rigid", bearings)

    sensors = []
    snames = set()
    for i, s in enumerate(spec.sensors):
        fld = f"sensors[{i}]"
        check_unique_name(file, fld, s.name, snames, "sensor")
        if s.floor not in names:
            raise InputError(file, f"{fld}.floor", f"unknown floor {s.floor!r} (floors: {sorted(names)})")
        d = np.zeros(3)
        if len(s.direction) not in (2, 3):
            raise InputError(file, f"{fld}.direction", "must have 2 (plan) or 3 entries")
        d[: len(s.direction)] = s.direction
        nrm = np.linalg.norm(d)
        if not np.isfinite(nrm) or nrm < 1e-12:
            raise InputError(file, f"{fld}.direction", f"zero or invalid direction vector {s.direction}")
        sensors.append(Sensor(s.name, [f.name for f in floors].index(s.floor),
                              _plan_point(file, f"{fld}.position_m", s.position_m), d / nrm))
    _positive(file, "gravity_m_s2", spec.gravity_m_s2, MAX_GRAVITY_M_S2, "m/s²")
    if not 9.7 <= spec.gravity_m_s2 <= 9.9:
        warn_implausible(file, "gravity_m_s2", f"{_num(spec.gravity_m_s2)} m/s² is not the Earth's 9.81 m/s²")
    ignored = set()
    for i, c in enumerate(spec.ignored_channels):
        if c in ignored:
            raise InputError(file, f"ignored_channels[{i}]", f"duplicate channel {excerpt(c)!r}")
        ignored.add(c)
    return BuildingModel(spec.name or path.stem, file, floors, dofs, K, ss.lambda_k, ss.lambda_c,
                         ss.damping_convention, ss.model == "rigid", bearings, sensors, list(spec.ignored_channels),
                         spec.gravity_m_s2)
