"""Measured datasets: a YAML manifest next to one CSV file per test.

Manifest (README.md, "Dataset")::

    name: building-2004-release-tests
    tests:
      - name: test5
        kind: release              # release | ground_motion | free_vibration
        file: tests/test5.csv      # relative to this manifest
        direction: [1.0, 0.0]      # release: plan direction of the imposed displacement
        initial_displacement: 0.11 # release: nominal value, m (a starting guess)
        initial_displacement_tolerance: 0.005  # release, optional: the reading's accuracy, ± m
        release_time_s: 1.0        # release, optional: time of the release in the CSV, s
      - name: eq1
        kind: ground_motion
        file: tests/eq1.csv
        ground_channels: {x: G1x, y: G1y, z: G1z}

Each CSV has the header ``time,<channel>,...``; time in s (uniformly sampled), accelerations
in m/s²; one column per accelerometer, named as a sensor of the building model.

Every problem is raised as :class:`drakeiso.errors.InputError` (one line,
``FILE: FIELD: problem``).
"""

import csv
import io
import os
import re
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Optional

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed

from drakeiso.errors import InputError, excerpt
from drakeiso.io.atomic import atomic_write_text
from drakeiso.io.typed_yaml import read_yaml_text

KINDS = ("release", "ground_motion", "free_vibration")
"""The test kinds a manifest may name."""

AXES = ("x", "y", "z")
"""Ground-acceleration components, in the order of :attr:`TestData.ground_m_s2` columns."""

MAX_RELEASE_M = 10.0
"""Largest release amplitude accepted, m."""

_UNIFORM_REL_TOL = 1e-3
"""Largest allowed deviation of a time step from the mean step, as a fraction of it."""


# --------------------------------------------------------------------------- schema


@dataclass
class TestSpec:
    """One test as listed in the manifest.

    Attributes:
        name: unique test name (also names the CSV that :func:`write_dataset` writes).
        kind: ``release`` (a quick release from an imposed displacement),
            ``ground_motion`` (response to measured ground shaking) or
            ``free_vibration`` (decay from an unknown initial state).
        file: CSV path, relative to the manifest's folder.
        direction: release only, required: plan direction ``[dx, dy]`` of the imposed
            displacement (any non-zero length; normalised on load).
        initial_displacement: release only, optional: nominal imposed displacement, m
            (a starting guess for identification, not the truth).
        initial_displacement_tolerance: release only, optional: the accuracy of that reading,
            ± m (the jack's or transducer's).  The diagnosis keeps each test's release
            amplitude within it (drakeiso.diagnose.ladder); without it the amplitude may move
            over [0.5, 1.6]× the reading.  It needs ``initial_displacement`` and must be
            > 0 and smaller than it.
        release_time_s: release only, optional (default 0): time of the release in the
            CSV's time column, s.  The record before it (the hold at u0) is dropped on load
            and the time shifted, so that t = 0 is the release (the first sample is the
            released state, the initial condition of drakeiso's simulation).  It must fall
            on a sample (within 1e-3 of the interval) and leave at least 2 samples.
        ground_channels: optional map axis (``x``/``y``/``z``) → CSV column holding the
            ground acceleration, m/s², along that axis; required for ``ground_motion``.
    """

    __test__ = False  # not a pytest test class

    name: str = ""
    kind: str = ""
    file: str = ""
    direction: Optional[list[float]] = None
    initial_displacement: Optional[float] = None
    initial_displacement_tolerance: Optional[float] = None
    release_time_s: Optional[float] = None
    ground_channels: dict[str, str] = field(default_factory=dict)


@dataclass
class DatasetManifest:
    """The manifest file.

    Attributes:
        name: dataset name.
        tests: the tests, in order.
    """

    name: str = ""
    tests: list[TestSpec] = field(default_factory=list)


# --------------------------------------------------------------------------- loaded data


@dataclass
class TestData:
    """One loaded test.

    Attributes:
        name: test name.
        kind: one of :data:`KINDS`.
        time_s: sample times, s, shape (n,), uniform and strictly increasing.
        channel_names: accelerometer names, one per column of ``accelerations_m_s2``.
        accelerations_m_s2: measured accelerations, m/s², shape (n, n_channels).
        direction: release: unit plan direction (2,) of the imposed displacement; else None.
        initial_displacement_m: release: nominal imposed displacement, m, or None.
        initial_displacement_tolerance_m: release: the accuracy of that reading, ± m, or None.
        ground_m_s2: ground acceleration, m/s², shape (n, 3) for x, y, z (zeros where a
            component is not measured), or None when the test has no ground channels.
        ground_channels: axis → CSV column the ground components came from (used again when
            writing; :func:`write_dataset` invents ``ground_<axis>`` names when empty).
        source: CSV path ("" if made in memory).
        release_time_s: release: time of the release in ``time_s``, s (0 after
            :func:`load_dataset`, which trims the record before it; a record made in memory
            with a hold before the release carries it to the manifest's ``release_time_s``).
        pre_release_m_s2: release: the accelerometer samples recorded before the release
            (the held building), m/s², shape (n_pre, n_channels), that :func:`load_dataset`
            trimmed off; None when the record starts at the release or keeps its hold.
            Identification's low-pass sees them before the record (IdentifyOptions.rest_before_s).
    """

    __test__ = False  # not a pytest test class

    name: str
    kind: str
    time_s: np.ndarray
    channel_names: list[str]
    accelerations_m_s2: np.ndarray
    direction: Optional[np.ndarray] = None
    initial_displacement_m: Optional[float] = None
    initial_displacement_tolerance_m: Optional[float] = None
    ground_m_s2: Optional[np.ndarray] = None
    ground_channels: dict[str, str] = field(default_factory=dict)
    source: str = ""
    release_time_s: float = 0.0
    pre_release_m_s2: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        self.time_s = np.asarray(self.time_s, dtype=float).reshape(-1)
        self.channel_names = list(self.channel_names)
        n = self.time_s.size
        self.accelerations_m_s2 = np.asarray(self.accelerations_m_s2, dtype=float).reshape(
            n, len(self.channel_names))
        if self.direction is not None:
            self.direction = np.asarray(self.direction, dtype=float).reshape(-1)
        if self.pre_release_m_s2 is not None:
            self.pre_release_m_s2 = np.asarray(self.pre_release_m_s2, dtype=float).reshape(
                -1, len(self.channel_names))
        if self.ground_m_s2 is not None:
            self.ground_m_s2 = np.asarray(self.ground_m_s2, dtype=float).reshape(n, 3)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.time_s.size)

    @property
    def dt_s(self) -> float:
        """Mean sample interval, s."""
        return float((self.time_s[-1] - self.time_s[0]) / (self.n_samples - 1))

    @property
    def sample_rate_hz(self) -> float:
        """Sample rate, Hz."""
        return 1.0 / self.dt_s

    def channel(self, name: str) -> np.ndarray:
        """The accelerations of channel ``name``, m/s², shape (n,)."""
        return self.accelerations_m_s2[:, self.channel_names.index(name)]


@dataclass
class Dataset:
    """A loaded dataset: its name, its tests in manifest order and the manifest path."""

    name: str
    tests: list[TestData]
    source: str = ""

    def test(self, name: str) -> TestData:
        """The test called ``name`` (KeyError if absent)."""
        for t in self.tests:
            if t.name == name:
                return t
        raise KeyError(name)


# --------------------------------------------------------------------------- loading


def load_dataset(path: str | os.PathLike, known_channels: set[str] | None = None,
                 ignored_channels: set[str] = frozenset(), allow_outside_files: bool = False,
                 keep_pre_release: bool = False) -> Dataset:
    """Load a manifest and its CSV files.

    Args:
        path: manifest (YAML) path.
        known_channels: sensor names of the building model.  When given, a CSV column that
            is neither known, ignored nor a ground channel is an error.  A ground column
            stays among the accelerometer channels only if it is also known.
        ignored_channels: columns to drop silently (the model marks them ignored).
        allow_outside_files: accept ``file:`` paths that resolve (symbolic links followed)
            outside the manifest's folder.  By default they are refused without being read.
        keep_pre_release: keep the samples before a test's ``release_time_s`` (and its
            time column as written; ``TestData.release_time_s`` then says where the release
            is).  By default they are dropped and t = 0 is the release.

    Raises:
        InputError: naming the file and field, for any problem in the manifest or a CSV.
    """
    path = Path(path)
    manifest = _load_manifest(path)
    _check_manifest(path, manifest)
    csv_paths = [resolve_data_file(path, f"tests[{i}].file", spec.file, allow_outside_files)
                 for i, spec in enumerate(manifest.tests)]  # every path checked before any is read
    tests = [_load_test(path, i, spec, known_channels, set(ignored_channels), csv_path, keep_pre_release)
             for i, (spec, csv_path) in enumerate(zip(manifest.tests, csv_paths))]
    return Dataset(name=manifest.name, tests=tests, source=str(path))


def _schema_fields(schema) -> str:
    return ", ".join(f.name for f in fields(schema))


def _one_line(exc: BaseException) -> str:
    """An exception's message with all whitespace runs collapsed to one space."""
    return " ".join(str(exc).split())


def _load_manifest(path: Path) -> DatasetManifest:
    """Parse the manifest YAML into :class:`DatasetManifest` (anchors and aliases refused
    before anything is expanded)."""
    text = read_yaml_text(path, "dataset manifest", "manifest")
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputError(path, "manifest", f"invalid YAML: {excerpt(_one_line(exc), 160)}") from None
    _check_structure(path, raw)
    try:
        return yaml_load_typed(schema=DatasetManifest, data=text)
    except RuntimeError as exc:
        unknown = re.search(r"The fields \[(.*)\] were unknown", str(exc))
        if unknown is None:
            raise InputError(path, "manifest", excerpt(_one_line(exc), 160)) from None
        raise InputError(path, excerpt(unknown.group(1).replace("'", "")),
                         f"unknown field (manifest fields: {_schema_fields(DatasetManifest)};"
                         f" test fields: {_schema_fields(TestSpec)})") from None
    except (ValueError, TypeError, AttributeError, AssertionError) as exc:
        raise InputError(path, "manifest", f"value of the wrong type: {excerpt(_one_line(exc), 160)}") from None


def _check_structure(path: Path, raw: object) -> None:
    """Root a mapping, ``tests`` a list of mappings (pydrake's own messages are terse)."""
    if raw is None:
        raise InputError(path, "manifest", "file is empty")
    if not isinstance(raw, dict):
        raise InputError(path, "manifest", "must be a mapping with the fields name and tests")
    if not isinstance(raw.get("tests", []), list):
        raise InputError(path, "tests", "must be a list of tests")
    for i, entry in enumerate(raw.get("tests", [])):
        if not isinstance(entry, dict):
            raise InputError(path, f"tests[{i}]",
                             f"must be a mapping ({_schema_fields(TestSpec)}), got {excerpt(entry)}")


def _check_manifest(path: Path, manifest: DatasetManifest) -> None:
    """Manifest-level checks and each test's spec."""
    if not manifest.name:
        raise InputError(path, "name", "missing")
    if not manifest.tests:
        raise InputError(path, "tests", "no tests listed")
    seen: set[str] = set()
    for i, spec in enumerate(manifest.tests):
        _check_spec(path, f"tests[{i}]", spec)
        if spec.name in seen:
            raise InputError(path, f"tests[{i}].name", f"duplicate test name {excerpt(spec.name)!r}")
        seen.add(spec.name)


def _check_spec(path: Path, where: str, spec: TestSpec) -> None:
    """Checks that need only the manifest entry."""
    for name in ("name", "kind", "file"):
        if not getattr(spec, name):
            raise InputError(path, f"{where}.{name}", "missing")
    if spec.kind not in KINDS:
        raise InputError(path, f"{where}.kind",
                         f"unknown kind {excerpt(spec.kind)!r} (expected one of {', '.join(KINDS)})")
    if spec.kind == "release":
        _check_release(path, where, spec)
    else:
        for name in ("direction", "initial_displacement", "initial_displacement_tolerance", "release_time_s"):
            if getattr(spec, name) is not None:
                raise InputError(path, f"{where}.{name}",
                                 f"only for release tests, not {spec.kind}")
    if spec.kind == "ground_motion" and not spec.ground_channels:
        raise InputError(path, f"{where}.ground_channels",
                         "a ground_motion test needs the columns of the ground accelerations")
    for axis in spec.ground_channels:
        if axis not in AXES:
            raise InputError(path, f"{where}.ground_channels.{excerpt(axis, 20)}",
                             f"unknown axis {excerpt(axis)!r} (expected x, y or z)")
    columns = list(spec.ground_channels.values())
    if len(set(columns)) != len(columns):
        raise InputError(path, f"{where}.ground_channels", f"two axes name the same column ({excerpt(columns)})")


def _check_release(path: Path, where: str, spec: TestSpec) -> None:
    if spec.direction is None:
        raise InputError(path, f"{where}.direction",
                         "a release test needs the plan direction [dx, dy]")
    d = np.asarray(spec.direction, dtype=float)
    if d.shape != (2,) or not np.all(np.isfinite(d)):
        raise InputError(path, f"{where}.direction",
                         f"must be two finite numbers [dx, dy], got {excerpt(spec.direction)}")
    if not np.any(d):
        raise InputError(path, f"{where}.direction", "must not be the zero vector")
    x0 = spec.initial_displacement
    if x0 is not None and not np.isfinite(x0):
        raise InputError(path, f"{where}.initial_displacement", f"must be finite, got {x0}")
    if x0 is not None and abs(x0) > MAX_RELEASE_M:
        raise InputError(path, f"{where}.initial_displacement",
                         f"{x0:g} m is implausibly large (at most {MAX_RELEASE_M:g} m)")
    tol = spec.initial_displacement_tolerance
    if tol is not None:
        if x0 is None:
            raise InputError(path, f"{where}.initial_displacement_tolerance",
                             "needs the reading it qualifies (initial_displacement)")
        if not (np.isfinite(tol) and 0 < tol < abs(x0)):
            raise InputError(path, f"{where}.initial_displacement_tolerance",
                             f"must be > 0 m and below the reading {abs(x0):g} m, got {tol}")
    tr = spec.release_time_s
    if tr is not None and not (np.isfinite(tr) and tr >= 0):
        raise InputError(path, f"{where}.release_time_s", f"must be a finite time >= 0 s, got {tr}")


def resolve_data_file(manifest_path: Path, field: str, name: str, allow_outside: bool = False) -> Path:
    """The path of a data file named in a manifest, resolved (symbolic links followed)
    inside the manifest's folder.  A path that leaves the folder (``../``, an absolute path
    elsewhere, a link pointing out) is refused without being read, unless ``allow_outside``."""
    base = Path(manifest_path).resolve().parent
    target = (base / name).resolve()
    if not allow_outside and not target.is_relative_to(base):
        raise InputError(manifest_path, field, f"{excerpt(name)!r} is outside the manifest's folder "
                         "(refused unread; allow it with --allow-outside-files / allow_outside_files=True)")
    return target


def _load_test(manifest_path: Path, index: int, spec: TestSpec,
               known: set[str] | None, ignored: set[str], csv_path: Path | None = None,
               keep_pre_release: bool = False) -> TestData:
    """Read the CSV of one test and sort its columns into channels and ground."""
    where = f"tests[{index}]"
    csv_path = manifest_path.parent / spec.file if csv_path is None else csv_path
    if csv_path.is_dir():
        raise InputError(manifest_path, f"{where}.file", f"is a directory, not a CSV file: {csv_path}")
    if not csv_path.is_file():
        raise InputError(manifest_path, f"{where}.file", f"CSV file not found: {csv_path}")
    header, data = read_csv_table(csv_path)
    columns = header[1:]
    ground, ground_columns = _ground_matrix(manifest_path, where, spec, csv_path, columns, data)
    channels = [c for c in columns if c not in ignored and
                (c not in ground_columns or (known is not None and c in known))]
    if known is not None:
        _check_known(csv_path, channels, known)
    if not channels:
        raise InputError(csv_path, "header", "no accelerometer columns")
    index_of = {c: j + 1 for j, c in enumerate(columns)}
    direction = None
    if spec.direction is not None:
        direction = np.asarray(spec.direction, dtype=float)
        direction = direction / np.linalg.norm(direction)
    release_time_s, pre_release = 0.0, None
    if spec.release_time_s:
        trimmed = _trim_to_release(manifest_path, where, csv_path, data, float(spec.release_time_s))
        if keep_pre_release:
            release_time_s = float(spec.release_time_s)
        else:
            pre_release = data[: len(data) - len(trimmed), [index_of[c] for c in channels]]
            data = trimmed
            ground, _ = _ground_matrix(manifest_path, where, spec, csv_path, columns, data)
    return TestData(
        name=spec.name, kind=spec.kind, time_s=data[:, 0], channel_names=channels,
        accelerations_m_s2=data[:, [index_of[c] for c in channels]],
        direction=direction, initial_displacement_m=spec.initial_displacement,
        initial_displacement_tolerance_m=spec.initial_displacement_tolerance,
        ground_m_s2=ground, ground_channels=dict(spec.ground_channels), source=str(csv_path),
        release_time_s=release_time_s, pre_release_m_s2=pre_release)


def _trim_to_release(manifest_path: Path, where: str, csv_path: Path, data: np.ndarray,
                     release_time_s: float) -> np.ndarray:
    """The rows of ``data`` from the sample at ``release_time_s`` (s) on, with the time
    column shifted by it (t = 0 at the release)."""
    t = data[:, 0]
    dt = (t[-1] - t[0]) / max(len(t) - 1, 1)
    k = int(np.argmin(np.abs(t - release_time_s)))
    if abs(t[k] - release_time_s) > 1e-3 * dt:
        raise InputError(manifest_path, f"{where}.release_time_s",
                         f"{release_time_s:g} s is not a sample time of {csv_path.name} "
                         f"({t[0]:g} .. {t[-1]:g} s every {dt:g} s)")
    if len(t) - k < 2:
        raise InputError(manifest_path, f"{where}.release_time_s",
                         f"{release_time_s:g} s leaves fewer than 2 samples in {csv_path.name}")
    out = data[k:].copy()
    out[:, 0] -= t[k]
    return out


def _ground_matrix(manifest_path: Path, where: str, spec: TestSpec, csv_path: Path,
                   columns: list[str], data: np.ndarray) -> tuple[np.ndarray | None, set[str]]:
    """(n, 3) ground accelerations (zeros for absent axes) and the columns used."""
    if not spec.ground_channels:
        return None, set()
    ground = np.zeros((data.shape[0], 3))
    for axis, column in spec.ground_channels.items():
        if column not in columns:
            raise InputError(manifest_path, f"{where}.ground_channels.{axis}",
                             f"column {excerpt(column)!r} not in {csv_path}")
        ground[:, AXES.index(axis)] = data[:, 1 + columns.index(column)]
    return ground, set(spec.ground_channels.values())


def _check_known(csv_path: Path, channels: list[str], known: set[str]) -> None:
    for c in channels:
        if c not in known:
            raise InputError(csv_path, f"column {excerpt(c, 40)!r}",
                             f"not a sensor of the building model (known: "
                             f"{', '.join(sorted(known)) or 'none'})")


# --------------------------------------------------------------------------- CSV


def read_csv_table(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """Read a ``time,<channel>,...`` CSV: its header and an (n, 1 + n_channels) array.

    Checks the header (first column ``time``, unique non-empty names), that every cell is a
    finite number, and that time is strictly increasing and uniformly sampled.
    """
    path = Path(path)
    rows = _csv_rows(path)
    if not rows:
        raise InputError(path, "header", "file is empty")
    (_, header), body = rows[0], rows[1:]
    header = [h.strip() for h in header]
    _check_header(path, header)
    if len(body) < 2:
        raise InputError(path, "rows", f"need at least 2 data rows, found {len(body)}")
    data = _numeric_matrix(path, header, body)
    _check_time(path, data[:, 0], [lineno for lineno, _ in body])
    return header, data


def _csv_rows(path: Path) -> list[tuple[int, list[str]]]:
    """Non-blank rows with their 1-based line numbers."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            return [(reader.line_num, row) for row in reader if any(c.strip() for c in row)]
    except UnicodeDecodeError as exc:
        raise InputError(path, "file", f"not UTF-8 text (byte {exc.start})") from None
    except csv.Error as exc:
        raise InputError(path, f"line {reader.line_num}", f"malformed CSV: {excerpt(str(exc))}") from None
    except OSError as exc:
        raise InputError(path, "file", f"cannot be read ({exc.strerror})") from None


def _check_header(path: Path, header: list[str]) -> None:
    if header[0] != "time":
        raise InputError(path, "header", f"must start with 'time', got {excerpt(header[0])!r}")
    seen: set[str] = set()
    for j, name in enumerate(header):
        if not name:
            raise InputError(path, "header", f"column {j + 1} has no name")
        if name in seen:
            raise InputError(path, "header", f"duplicate column {excerpt(name)!r}")
        seen.add(name)


def _numeric_matrix(path: Path, header: list[str],
                    body: list[tuple[int, list[str]]]) -> np.ndarray:
    """The body as floats; InputError naming the line and column of the first bad cell."""
    for lineno, row in body:
        if len(row) != len(header):
            raise InputError(path, f"line {lineno}",
                             f"expected {len(header)} cells, found {len(row)}")
    try:
        data = np.array([row for _, row in body], dtype=float)
    except ValueError:
        _raise_first_non_numeric(path, header, body)
        raise  # not reached
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        r, c = bad[0]
        raise InputError(path, f"column {excerpt(header[c], 40)!r}",
                         f"{float(data[r, c])} value at line {body[r][0]} (row {r + 1})")
    return data


def _raise_first_non_numeric(path: Path, header: list[str],
                             body: list[tuple[int, list[str]]]) -> None:
    for r, (lineno, row) in enumerate(body, start=1):
        for name, cell in zip(header, row):
            try:
                float(cell)
            except ValueError:
                raise InputError(path, f"column {excerpt(name, 40)!r}",
                                 f"non-numeric value {excerpt(cell.strip())!r} at line {lineno} "
                                 f"(row {r})") from None


def _check_time(path: Path, t: np.ndarray, linenos: list[int]) -> None:
    """Strictly increasing and uniform to :data:`_UNIFORM_REL_TOL` of the mean step."""
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise InputError(path, "time",
                         f"not strictly increasing at line {linenos[k + 1]}: "
                         f"{float(t[k + 1])!r} s after {float(t[k])!r} s")
    mean_step = (t[-1] - t[0]) / steps.size
    deviation = np.abs(steps - mean_step)
    k = int(np.argmax(deviation))
    if deviation[k] > _UNIFORM_REL_TOL * mean_step:
        raise InputError(path, "time",
                         f"non-uniform sampling: max deviation of a step from the mean step "
                         f"{mean_step:.6g} s is {deviation[k]:.3g} s (at line {linenos[k + 1]})")


# --------------------------------------------------------------------------- writing


def _csv_stem(name: str) -> str:
    """A file-name-safe version of a test name."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "test"


def _ground_column_names(test: TestData) -> dict[str, str]:
    """Axis → column for the ground components written to the CSV."""
    if test.ground_m_s2 is None:
        return {}
    return dict(test.ground_channels) or {axis: f"ground_{axis}" for axis in AXES}


def format_test_csv(test: TestData) -> str:
    """The CSV text of one test (17 significant digits: exact float round trip)."""
    ground_columns = _ground_column_names(test)
    extra = {c: a for a, c in ground_columns.items() if c not in test.channel_names}
    header = ["time", *test.channel_names, *extra]
    columns = [test.time_s[:, None], test.accelerations_m_s2]
    columns += [test.ground_m_s2[:, [AXES.index(a)]] for a in extra.values()]
    buffer = io.StringIO()
    buffer.write(",".join(header) + "\n")
    np.savetxt(buffer, np.hstack(columns), fmt="%.17g", delimiter=",")
    return buffer.getvalue()


def _spec_dict(test: TestData, file: str) -> dict:
    """The manifest entry of one test."""
    entry: dict = {"name": test.name, "kind": test.kind, "file": file}
    if test.direction is not None:
        entry["direction"] = [float(v) for v in test.direction]
    if test.initial_displacement_m is not None:
        entry["initial_displacement"] = float(test.initial_displacement_m)
    if test.initial_displacement_tolerance_m is not None:
        entry["initial_displacement_tolerance"] = float(test.initial_displacement_tolerance_m)
    if test.release_time_s:
        entry["release_time_s"] = float(test.release_time_s)
    ground_columns = _ground_column_names(test)
    if ground_columns:
        entry["ground_channels"] = ground_columns
    return entry


def write_dataset(path_yaml: str | os.PathLike, dataset: Dataset) -> Path:
    """Write ``dataset`` as a manifest at ``path_yaml`` plus one CSV per test.

    CSVs go to ``<manifest stem>/<test name>.csv`` next to the manifest; every file is
    written atomically, the manifest last.  Values are printed with 17 significant digits,
    so :func:`load_dataset` gives back bit-identical arrays.  A test's trimmed
    ``pre_release_m_s2`` is written back before the release (``release_time_s``).  Returns
    the manifest path.
    """
    path_yaml = Path(path_yaml)
    entries: list[dict] = []
    files: set[str] = set()
    for i, test in enumerate(dataset.tests):
        test = _with_hold(test)
        file = f"{path_yaml.stem}/{_csv_stem(test.name)}.csv"
        if file in files:  # two names that differ only in unsafe characters
            file = file.replace(".csv", f"_{i}.csv")
        files.add(file)
        atomic_write_text(path_yaml.parent / file, format_test_csv(test))
        entries.append(_spec_dict(test, file))
    text = yaml.safe_dump({"name": dataset.name, "tests": entries}, sort_keys=False,
                          default_flow_style=None)
    return atomic_write_text(path_yaml, text)


def _with_hold(test: TestData) -> TestData:
    """``test`` with its trimmed pre-release samples put back before t = 0 (time shifted so
    the record starts at 0 and ``release_time_s`` is the release); unchanged without them."""
    pre = test.pre_release_m_s2
    if pre is None or len(pre) == 0 or test.ground_m_s2 is not None or test.release_time_s:
        return test
    dt = 1.0 / test.sample_rate_hz
    n = len(pre)
    t = np.concatenate([test.time_s[0] + dt * np.arange(-n, 0), test.time_s]) + n * dt - test.time_s[0]
    return replace(test, time_s=t, accelerations_m_s2=np.vstack([pre, test.accelerations_m_s2]),
                   release_time_s=float(t[n]), pre_release_m_s2=None)


def check_uniform_sampling(dataset: Dataset, rel_tol: float = 1e-6) -> float:
    """The common sample rate, Hz, of all tests; InputError if they differ by more than
    ``rel_tol`` (relative)."""
    if not dataset.tests:
        raise InputError(dataset.source or dataset.name, "tests", "no tests")
    first = dataset.tests[0]
    for i, test in enumerate(dataset.tests[1:], start=1):
        if abs(test.sample_rate_hz - first.sample_rate_hz) > rel_tol * first.sample_rate_hz:
            raise InputError(dataset.source or dataset.name, f"tests[{i}].time",
                             f"test '{test.name}' is sampled at {test.sample_rate_hz:.6g} Hz, "
                             f"test '{first.name}' at {first.sample_rate_hz:.6g} Hz")
    return first.sample_rate_hz
