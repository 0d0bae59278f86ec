"""Loading a YAML file into a dataclass schema with one-line errors (all our file formats)."""
from pathlib import Path

from pydrake.common.yaml import yaml_load_typed

from drakeiso.errors import InputError


def load_typed_yaml(path, schema, what: str):
    """``yaml_load_typed`` of ``path`` into ``schema``; unknown fields, wrong types and a
    missing file become an InputError naming the file (``what``: e.g. "model file")."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, None, f"{what} not found")
    try:
        return yaml_load_typed(schema=schema, filename=str(path))
    except RuntimeError as e:
        raise InputError(path, None, str(e).splitlines()[0]) from None
    except (ValueError, TypeError, AssertionError) as e:
        raise InputError(path, None, f"bad value: {str(e).splitlines()[0]}") from None
    except Exception as e:  # noqa: BLE001 - YAML syntax errors (yaml.YAMLError and kin)
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise InputError(path, None, f"YAML syntax error: {first}") from None


def check_unique_name(file, field: str, name: str, seen: set, what: str):
    """A non-empty name not used before in ``seen`` (which it joins)."""
    if not name:
        raise InputError(file, f"{field}.name", "missing")
    if name in seen:
        raise InputError(file, f"{field}.name", f"duplicate {what} name {name!r}")
    seen.add(name)
