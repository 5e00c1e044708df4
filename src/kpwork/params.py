"""Load and validate a notebook's parameters before any work is done.

The schema of every stage is data: ``assets/schema/<stem>.yaml`` lists, for its notebook,
each key with its type (``int``, ``float``, ``bool``, ``str``, ``path``, ``int_list``,
``float_list``, ``str_list``: lists are YAML lists, ``[1, 2, 3]``), an optional range
(``min``/``max``) or set of ``choices``, and a one-line ``doc``. A loaded value has its type: a
``float_list`` is a tuple of floats (``[1, 2]`` reads as ``(1.0, 2.0)``), an ``int_list`` a
tuple of ints, a ``str_list`` a tuple of strings. A rule the doc states is a schema field too,
so that it is checked before a kernel starts:

- ``finite: false`` lets a number be ``.inf`` or ``.nan`` (otherwise every number, list items
  included, must be finite);
- ``multiple_of: n`` (int), ``length: n``, ``contains: x`` and ``empty: true`` (lists; a
  list may be empty only with ``empty: true``);
- ``lt``, ``le``, ``gt``, ``ge``: a number, or another key of the stage, the value (each item
  of a list) must be below / at most / above / at least;
- ``scaled_multiple_of: {by: key, of: n, when: {key: value}}``: value times ``key`` is a whole
  multiple of ``n`` (where every ``when`` key has its value).

A key whose value a library config object takes says so: ``config: <module>.<Class>.<field>``
(module relative to ``kpwork``). :func:`build` makes that object from a stage's params, so the
params are the one source of the values the figures are made with, and
``tests/test_params.py`` checks every binding: the field exists, and a default the class gives
it is the default profile's value (or, for a dataset switch that is off by default, the
class's declared neutral value).

An unknown key, a missing key, a wrong type, an out-of-range value or a broken rule raises
:class:`ParamsError` whose message names the key, the value and the source file. The YAML is
read with YAML 1.2's numbers (``4.6e2`` and ``1e-6`` are numbers, not strings) and a key
written twice is an error, not "the last one wins".
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml

from .fileio import resolve

_SCHEMA_DIR = Path(__file__).parent / "assets" / "schema"
PROFILES = ("smoke", "default", "paper")


class ParamsError(ValueError):
    """A parameter file or parameters cell does not match its stage's schema."""


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 exponent floats and duplicate keys refused.

    PyYAML implements YAML 1.1, where a float needs a dot and a signed exponent (``4.6e2`` and
    ``1e-6`` are strings); it has no option for either rule, and the YAML 1.2 loader
    (ruamel.yaml) is not a dependency, so both are a few lines on top of the safe loader.
    """

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise ParamsError(
                    f"key {key!r} is written twice (lines "
                    f"{seen[key] + 1} and {key_node.start_mark.line + 1})"
                )
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


# Only the forms YAML 1.1 misses (an exponent without a dot or without a sign); the int
# resolver, registered first, still reads "5" as an int.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+$"),
    list("-+.0123456789"),
)


def read_yaml(path: str | Path) -> Any:
    """Read a YAML file with :class:`_Loader` (YAML 1.2 numbers, no duplicate keys)."""
    with open(path) as f:
        return yaml.load(f, Loader=_Loader)  # noqa: S506  (a SafeLoader subclass)


class Params:
    """Validated, read-only parameters with attribute access (``P.n_views``)."""

    def __init__(self, stem: str, values: dict[str, Any], source: str) -> None:
        object.__setattr__(self, "_stem", stem)
        object.__setattr__(self, "_values", MappingProxyType(dict(values)))
        object.__setattr__(self, "_source", source)

    def __getattr__(self, key: str) -> Any:
        try:
            return self._values[key]
        except KeyError:
            raise AttributeError(f"{self._stem} has no parameter {key!r}") from None

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError("Params are read-only; change the YAML or the parameters cell")

    def as_dict(self) -> dict[str, Any]:
        """Plain values, lists as lists (what papermill injects and a YAML file holds)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in self._values.items()}

    @property
    def source(self) -> str:
        return self._source

    @property
    def stem(self) -> str:
        return self._stem

    def __repr__(self) -> str:
        return f"Params({self._stem!r}, source={self._source!r}, {dict(self._values)})"


@functools.lru_cache(maxsize=1)
def schemas() -> dict[str, dict[str, dict]]:
    """All stage schemas: ``{stem: {key: spec}}``, one file per stem in ``assets/schema/``."""
    return {f.stem: read_yaml(f) or {} for f in sorted(_SCHEMA_DIR.glob("*.yaml"))}


def keys(stem: str) -> list[str]:
    """The parameter names of a stage, in schema order."""
    return list(_schema(stem))


def _schema(stem: str) -> dict[str, dict]:
    s = schemas()
    if stem not in s:
        raise ParamsError(f"no parameter schema for stage {stem!r}; known: {sorted(s)}")
    return s[stem]


def params_path(stem: str, profile: str) -> Path:
    if profile not in PROFILES:
        raise ParamsError(f"unknown profile {profile!r}; choose one of {PROFILES}")
    return resolve(Path("params") / profile / f"{stem}.yaml")


def load(stem: str, path: str | Path | None = None, profile: str = "default") -> Params:
    """Read and validate ``params/<profile>/<stem>.yaml`` (or ``path``)."""
    path = resolve(path) if path is not None else params_path(stem, profile)
    try:
        values = read_yaml(path)
    except OSError as e:
        raise ParamsError(f"cannot read parameter file {path}: {e}") from e
    except yaml.YAMLError as e:
        raise ParamsError(f"{path}: not valid YAML: {e}") from e
    except ParamsError as e:
        raise ParamsError(f"{path}: {e}") from e
    if not isinstance(values, dict):
        raise ParamsError(f"{path}: expected a mapping of key: value, got {type(values).__name__}")
    return validate(stem, values, source=str(path))


def validate(stem: str, values: dict[str, Any], source: str = "parameters cell") -> Params:
    """Check ``values`` against the stage schema; return :class:`Params` or raise."""
    schema = _schema(stem)
    unknown = [k for k in values if k not in schema]
    if unknown:
        k = unknown[0]
        raise ParamsError(
            f"{source}: unknown key {k!r} (value {values[k]!r}) for stage {stem}; "
            f"known keys: {', '.join(schema)}"
        )
    missing = [k for k in schema if k not in values]
    if missing:
        raise ParamsError(f"{source}: missing key(s) {missing} for stage {stem}")
    for k, spec in schema.items():
        _check(k, values[k], spec, source)
    typed = {k: _typed(values[k], schema[k]["type"]) for k in schema}
    for k, spec in schema.items():
        _check_rules(k, typed, spec, schema, source)
    return Params(stem, typed, source)


_ITEM = {"int_list": int, "float_list": float, "str_list": str}


def _typed(value: Any, t: str) -> Any:
    """A checked value in its loaded form: lists become tuples of their item type."""
    if t in _ITEM:
        return tuple(_ITEM[t](x) for x in value)
    return value


def _check(key: str, value: Any, spec: dict, source: str) -> None:
    t = spec["type"]

    def fail(why: str) -> None:
        raise ParamsError(f"{source}: key {key!r} has value {value!r}: {why}")

    if t == "bool":
        if not isinstance(value, bool):
            fail("expected true or false")
        return
    if t == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            fail("expected an integer")
        if "choices" in spec and value not in spec["choices"]:
            fail(f"expected one of {spec['choices']}")
        nums = [value]
    elif t == "float":
        if isinstance(value, bool) or not isinstance(value, int | float):
            fail("expected a number")
        if "choices" in spec and value not in spec["choices"]:
            fail(f"expected one of {spec['choices']}")
        nums = [float(value)]
    elif t in ("str", "path"):
        if not isinstance(value, str) or (t == "path" and not value.strip()):
            fail("expected a string" if t == "str" else "expected a non-empty path")
        if "choices" in spec and value not in spec["choices"]:
            fail(f"expected one of {spec['choices']}")
        return
    elif t == "str_list":
        items = _list_items(value, t, fail, spec.get("empty", False))
        if not all(isinstance(x, str) for x in items):
            fail("expected a list of strings such as [a, b]")
        bad = [x for x in items if "choices" in spec and x not in spec["choices"]]
        if bad:
            fail(f"{bad[0]!r} is not one of {spec['choices']}")
        if len(set(items)) != len(items):
            fail("a value is repeated")
        return
    elif t in ("int_list", "float_list"):
        nums = _list_items(value, t, fail, spec.get("empty", False))
        kinds = (int,) if t == "int_list" else (int, float)
        if not all(isinstance(x, kinds) and not isinstance(x, bool) for x in nums):
            fail(f"expected a list of {'integers' if t == 'int_list' else 'numbers'}")
    else:  # a schema bug, not a user error
        raise RuntimeError(f"schema type {t!r} of {key!r} is not supported")
    if not spec.get("finite", True):
        nums = [x for x in nums if math.isfinite(x)]
    elif not all(math.isfinite(x) for x in nums):
        # NaN passes every comparison with min and max, and would drop a study point later
        fail("expected a finite number" + (" in every item" if t.endswith("_list") else ""))
    lo, hi = spec.get("min"), spec.get("max")
    for x in nums:
        if lo is not None and x < lo or hi is not None and x > hi:
            fail(
                f"out of range [{lo if lo is not None else '-inf'}, "
                f"{hi if hi is not None else 'inf'}]"
            )


def _list_items(value: Any, t: str, fail, empty: bool = False) -> list:
    """The items of list parameter ``value`` (type ``t``), or ``fail`` with what a list looks
    like; an empty list fails unless the schema says ``empty: true``."""
    example = {"int_list": "[1, 2, 3]", "float_list": "[0.5, 1.0]", "str_list": "[a, b]"}[t]
    if not isinstance(value, list | tuple):
        fail(f"expected a YAML list such as {example}")
    if not value and not empty:
        fail("expected at least one value")
    return list(value)


_COMPARE = {
    "lt": (lambda a, b: a < b, "below"),
    "le": (lambda a, b: a <= b, "at most"),
    "gt": (lambda a, b: a > b, "above"),
    "ge": (lambda a, b: a >= b, "at least"),
}


def _check_rules(key: str, values: dict[str, Any], spec: dict, schema: dict, source: str) -> None:
    """The rules of ``spec`` that its doc states (see the module doc); types are checked."""
    value, t = values[key], spec["type"]

    def fail(why: str) -> None:  # a list shown as written, not as its loaded tuple
        shown = list(value) if t in _ITEM else value
        raise ParamsError(f"{source}: key {key!r} has value {shown!r}: {why}")

    items = list(value) if t in _ITEM else [value]
    if "length" in spec and len(items) != spec["length"]:
        fail(f"expected {spec['length']} values, got {len(items)}")
    if "contains" in spec and not any(math.isclose(x, spec["contains"]) for x in items):
        fail(f"must contain {spec['contains']}")
    if "multiple_of" in spec:
        bad = [x for x in items if x % spec["multiple_of"]]
        if bad:
            fail(f"must be a multiple of {spec['multiple_of']}")
    for op, (ok, words) in _COMPARE.items():
        if op not in spec:
            continue
        bound, name = spec[op], ""
        if isinstance(bound, str):  # another key of the stage
            if bound not in schema:
                raise RuntimeError(f"schema rule {op}: {bound!r} of {key!r} names no key")
            bound, name = values[bound], f"{bound} = "
        bad = [x for x in items if not ok(x, bound)]
        if bad:
            fail(f"must be {words} {name}{bound!r}")
    rule = spec.get("scaled_multiple_of")
    if rule and all(values[k] == v for k, v in rule.get("when", {}).items()):
        scaled = value * values[rule["by"]]
        n = round(scaled)
        if abs(scaled - n) > 1e-9 * max(1.0, abs(scaled)) or n % rule["of"]:
            when = "".join(f" (with {k} = {v!r})" for k, v in rule.get("when", {}).items())
            fail(
                f"times {rule['by']} = {values[rule['by']]!r} gives {scaled:g}, which must be "
                f"a whole multiple of {rule['of']}{when}"
            )


def parameters_cell(stem: str) -> str:
    """The source of notebook ``stem``'s tagged parameters cell: the default profile's values,
    in schema order, as Python literals (what ``make params-cells`` writes into
    ``notebooks/<stem>.py`` and ``tests/test_notebook_sources.py`` compares it with)."""
    values = read_yaml(params_path(stem, "default"))
    lines = [f"# Parameters (papermill overrides these from params/<profile>/{stem}.yaml)"]
    lines += [f"{k} = {_literal(values[k])}" for k in keys(stem)]
    return "\n".join(lines)


def _literal(v: Any) -> str:
    """``v`` as the Python literal ruff's formatter keeps (double-quoted strings)."""
    if isinstance(v, list):
        return "[" + ", ".join(_literal(x) for x in v) + "]"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float) and not math.isfinite(v):
        raise ParamsError(f"a default of {v!r} has no literal; write the notebook's cell by hand")
    return repr(v)


def write_parameters_cell(stem: str, notebook: Path) -> bool:
    """Rewrite the tagged parameters cell of jupytext source ``notebook`` from the default
    profile; True when it changed."""
    text = notebook.read_text()
    tag = '# %% tags=["parameters"]\n'
    start = text.index(tag) + len(tag)
    end = text.find("\n# %%", start)
    end = len(text) if end < 0 else end
    new = text[:start] + parameters_cell(stem) + "\n" + text[end:]
    if new != text:
        notebook.write_text(new)
    return new != text


def bindings(stem: str) -> dict[str, tuple[str, str]]:
    """``{key: (class path, field)}`` of the keys of ``stem`` that a config object takes."""
    return {k: tuple(s["config"].rsplit(".", 1)) for k, s in _schema(stem).items() if "config" in s}


def class_path(cls: type) -> str:
    """``cls``'s name as a binding writes it: ``control_sim.servo.VSConfig``."""
    return f"{cls.__module__.removeprefix('kpwork.')}.{cls.__qualname__}"


def build(cls: type, P: Params, **extra: Any):
    """``cls`` made from the keys of ``P``'s stage bound to it (``config:`` in the schema) plus
    ``extra``, the fields computed from several keys or from other inputs; a field given both
    ways is an error, as is a class no key of the stage is bound to."""
    target = class_path(cls)
    kw = {f: getattr(P, k) for k, (c, f) in bindings(P.stem).items() if c == target}
    if not kw:
        raise ValueError(f"no parameter of {P.stem} is bound to {target}")
    both = sorted(set(kw) & set(extra))
    if both:
        raise ValueError(f"{target}: {both} come from the params and from the caller")
    return cls(**kw, **extra)


if __name__ == "__main__":  # make params-cells: every notebook's parameters cell from its default
    import sys

    root = Path(__file__).resolve().parents[2]
    for stem in sys.argv[1:] or list(schemas()):
        if write_parameters_cell(stem, root / "notebooks" / f"{stem}.py"):
            print(f"notebooks/{stem}.py: parameters cell rewritten from params/default")
