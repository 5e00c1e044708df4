import ast
import dataclasses
import importlib
import json
from pathlib import Path

import pytest
import yaml

from kpwork import params

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _parameters_cell_names(nb_path: Path) -> list[str]:
    nb = json.loads(nb_path.read_text())
    cells = [c for c in nb["cells"] if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(cells) == 1, f"{nb_path.name} needs exactly one cell tagged 'parameters'"
    tree = ast.parse("".join(cells[0]["source"]))
    names = []
    for node in tree.body:
        assert isinstance(node, ast.Assign), f"{nb_path.name}: parameters cell: assignments only"
        names += [t.id for t in node.targets]
        # a literal: a scalar, or a list of scalars (a list parameter)
        assert _is_literal(node.value), f"{nb_path.name}: parameters must be literals"
    return names


def _is_literal(node) -> bool:
    """A constant, a negated constant, or a list of those."""
    if isinstance(node, ast.List):
        return all(_is_literal(e) and not isinstance(e, ast.List) for e in node.elts)
    v = node.operand if isinstance(node, ast.UnaryOp) else node
    return isinstance(v, ast.Constant)


def test_there_are_notebooks():
    assert NOTEBOOKS


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.stem)
@pytest.mark.parametrize("profile", params.PROFILES)
def test_yaml_keys_match_parameters_cell_and_schema(nb, profile):
    names = _parameters_cell_names(nb)
    values = yaml.safe_load(params.params_path(nb.stem, profile).read_text())
    assert list(values) == names == params.keys(nb.stem)
    params.load(nb.stem, profile=profile)  # every shipped YAML validates


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebooks_committed_without_outputs(nb):
    for c in json.loads(nb.read_text())["cells"]:
        if c["cell_type"] == "code":
            assert not c.get("outputs") and not c.get("execution_count")
            assert "def " not in "".join(c["source"]), "no functions in notebooks"


STEM = "01_camera_calibration"


def _good():
    return yaml.safe_load(params.params_path(STEM, "smoke").read_text())


@pytest.mark.parametrize(
    "change, pattern",
    [
        ({"n_veiws": 5}, r"unknown key 'n_veiws' \(value 5\)"),
        ({"n_views": "ten"}, r"key 'n_views' has value 'ten': expected an integer"),
        ({"n_views": 2.5}, r"'n_views' has value 2.5: expected an integer"),
        ({"fix_k3": 1}, r"'fix_k3' has value 1: expected true or false"),
        ({"n_views": True}, r"'n_views' has value True: expected an integer"),
        ({"n_views": 1}, r"'n_views' has value 1: out of range \[3, 500\]"),
        ({"k1": 3.0}, r"'k1' has value 3.0: out of range"),
        ({"supersample": 2}, r"'supersample' has value 2: expected one of \[1, 3, 5\]"),
        (
            {"views_ladder": [6, "x"]},
            r"'views_ladder' has value \[6, 'x'\]: expected a list of int",
        ),
        ({"views_ladder": [6, 10.5]}, r"'views_ladder' has value \[6, 10.5\]: expected a list of"),
        ({"views_ladder": [2, 6]}, r"'views_ladder' has value \[2, 6\]: out of range"),
        ({"views_ladder": "6, 10"}, r"'views_ladder' has value '6, 10': expected a YAML list"),
        ({"views_ladder": []}, r"'views_ladder' has value \[\]: expected at least one value"),
    ],
)
def test_bad_values_name_key_value_and_file(tmp_path, change, pattern):
    values = _good()
    values.update(change)
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(values))
    with pytest.raises(params.ParamsError, match=pattern) as e:
        params.load(STEM, f)
    assert str(f) in str(e.value)


def test_missing_key_and_bad_yaml(tmp_path):
    values = _good()
    del values["seed"]
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(values))
    with pytest.raises(params.ParamsError, match=r"missing key\(s\) \['seed'\]"):
        params.load(STEM, f)
    f.write_text("seed: [")
    with pytest.raises(params.ParamsError, match="not valid YAML"):
        params.load(STEM, f)
    with pytest.raises(params.ParamsError, match="unknown profile"):
        params.load(STEM, profile="fast")


def test_params_are_read_only_and_lists_load_typed():
    P = params.load(STEM, profile="smoke")
    with pytest.raises(AttributeError):
        P.seed = 3
    # a YAML list loads as a tuple of its item type; as_dict gives it back as a list, and the
    # values validate again unchanged (what papermill injects into the notebook)
    values = _good()
    values["noise_ladder_px"] = [0, 1, 2.5]
    P = params.validate(STEM, values)
    assert P.noise_ladder_px == (0.0, 1.0, 2.5) and all(type(v) is float for v in P.noise_ladder_px)
    assert P.views_ladder == tuple(values["views_ladder"]) and type(P.views_ladder[0]) is int
    assert P.as_dict()["noise_ladder_px"] == [0.0, 1.0, 2.5]
    assert params.validate(STEM, P.as_dict()).as_dict() == P.as_dict()
    # an empty list only where the schema allows it
    values = yaml.safe_load(params.params_path("04_train_keypoints", "smoke").read_text())
    assert (
        params.validate("04_train_keypoints", {**values, "refine_robots": []}).refine_robots == ()
    )
    with pytest.raises(params.ParamsError, match="'conditions' has value \\[\\]"):
        params.validate("04_train_keypoints", {**values, "conditions": []})


def test_cross_key_checks():
    # the schema's rule stops it before a kernel starts; the stage's own check agrees
    from kpwork.stages.camera_calibration import check_stage_params

    values = _good()
    values["view_distance_min_m"] = 0.9
    with pytest.raises(
        params.ParamsError,
        match=r"'view_distance_min_m' has value 0.9: must be "
        r"below view_distance_max_m = 0.5",
    ):
        params.validate(STEM, values)
    with pytest.raises(params.ParamsError, match="view_distance_min_m = 0.9 must be below"):
        check_stage_params(params.Params(STEM, values, "cell"))


def test_schema_bounds_are_numbers():
    # YAML reads 1e-6 as a string: every min/max must have parsed as a number
    for stem, schema in params.schemas().items():
        for key, spec in schema.items():
            for b in ("min", "max"):
                if b in spec:
                    assert isinstance(spec[b], int | float), (stem, key, b, spec[b])


def _bound_class(path: str) -> type:
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(f"kpwork.{module}"), name)


@pytest.mark.parametrize("stem", sorted(params.schemas()))
def test_config_bindings_name_real_fields_and_default_to_the_default_profile(stem):
    """Each ``config:`` binding names a field of a dataclass; a default the class gives that
    field is the default profile's value (the figures' value), or, for a dataset switch that
    is off by default, the class's declared neutral value: no second default that disagrees."""
    P = params.load(stem, profile="default")
    drift = []
    for key, (path, field) in params.bindings(stem).items():
        cls = _bound_class(path)
        fields = {f.name: f for f in dataclasses.fields(cls)}
        assert field in fields, f"{stem}: {key} is bound to {path}.{field}, which has no such field"
        default = fields[field].default
        if default is dataclasses.MISSING:
            continue
        neutral = getattr(cls, "NEUTRAL", {})
        if default != getattr(P, key) and not (field in neutral and neutral[field] == default):
            drift.append(f"{path}.{field} = {default!r} but {key} = {getattr(P, key)!r}")
    assert not drift, drift


def test_build_takes_the_bound_keys_and_refuses_a_value_given_twice():
    from kpwork.control_sim import servo

    P = params.load("07_control_simulation", profile="smoke")
    cfg = params.build(servo.VSConfig, P, gain=0.7)
    assert (cfg.gain, cfg.update_step_rad, cfg.rest_frames) == (
        0.7,
        P.vs_update_step_rad,
        P.vs_rest_frames,
    )
    bound = {
        f for c, f in params.bindings(P.stem).values() if c == params.class_path(servo.VSConfig)
    }
    assert bound and all(
        getattr(cfg, f) == getattr(P, k)
        for k, (c, f) in params.bindings(P.stem).items()
        if f in bound and c.endswith("VSConfig")
    )
    with pytest.raises(ValueError, match="from the params and from the caller"):
        params.build(servo.VSConfig, P, gain=0.7, rest_frames=3)
    with pytest.raises(ValueError, match="no parameter of 07_control_simulation is bound"):
        params.build(params.Params, P)
