"""Starting points of the identification benchmarks (scripts/bench_stage1_*.py): a parameter
spec written again with its initial values replaced."""
from __future__ import annotations

from pathlib import Path


def write_start_spec(template: Path, path: Path, start: dict, tests, overrides=()) -> Path:
    """Write the parameter spec ``template`` (YAML) to ``path``, atomically, with each
    parameter's ``initial`` from ``start`` ({name: value in the parameter's unit}; a per-test
    parameter's values under ``name[test]`` for each name in ``tests``, as
    ``initial_per_test``) and its ``options`` updated by ``overrides`` ("key=YAML value")."""
    import yaml

    from drakeiso.io.atomic import atomic_write_text

    spec = yaml.safe_load(Path(template).read_text())
    for item in overrides:
        key, _, val = item.partition("=")
        spec["options"][key] = yaml.safe_load(val)
    for p in spec["parameters"]:
        if p.get("per_test"):
            p["initial_per_test"] = {n: start[f"{p['name']}[{n}]"] for n in tests}
        else:
            p["initial"] = start[p["name"]]
    atomic_write_text(path, yaml.safe_dump(spec, sort_keys=False))
    return path
