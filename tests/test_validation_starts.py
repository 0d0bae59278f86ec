"""The benchmarks' start-spec writer (drakeiso.validation.starts)."""
import yaml

from drakeiso.validation.starts import write_start_spec


def test_start_spec_replaces_every_initial_value_and_the_named_options(tmp_path):
    """Each shared parameter's ``initial`` and each per-test one's ``initial_per_test`` come
    from the start; options named in the overrides are set (YAML-typed), the others kept;
    nothing else of the spec changes."""
    template = tmp_path / "spec.yaml"
    spec = {"options": {"max_evaluations": 100, "restarts": 2},
            "parameters": [{"name": "u_y", "path": "isolation.lumped.hysteresis.u_y_m", "lower": 0.005,
                            "upper": 0.03, "initial": 0.014},
                           {"name": "u0", "path": "initial_displacement", "per_test": True, "lower": 0.05,
                            "upper": 0.2}]}
    template.write_text(yaml.safe_dump(spec, sort_keys=False))
    start = {"u_y": 0.0161, "u0[t1]": 0.101, "u0[t2]": 0.087}
    out = write_start_spec(template, tmp_path / "start.yaml", start, ["t1", "t2"], ["restarts=0", "tolx=1.0e-6"])
    got = yaml.safe_load(out.read_text())
    assert got["parameters"][0]["initial"] == 0.0161
    assert got["parameters"][1]["initial_per_test"] == {"t1": 0.101, "t2": 0.087}
    assert got["options"] == {"max_evaluations": 100, "restarts": 0, "tolx": 1e-6}
    for key in ("name", "path", "lower", "upper"):
        assert [p[key] for p in got["parameters"]] == [p[key] for p in spec["parameters"]]
