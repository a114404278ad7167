"""Tests for the curve document parser/validator (nurbs_interp_ros.core.document) and the
params-file locator (nurbs_interp_ros.config)."""
from __future__ import annotations

import copy
import json
import math
import pickle
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from nurbs_interp_ros import config as cfg
from nurbs_interp_ros.config import default_limits, load_document
from nurbs_interp_ros.core.document import (
    LIMIT_KEYS,
    CurveDocument,
    DocumentError,
    Limits,
    chord_length_knots,
    parse_document,
)

ROOT = Path(__file__).resolve().parents[1]
BUTTERFLY = ROOT / "nurbs_interp_ros" / "data" / "butterfly.json"
CONFIG_YAML = ROOT / "config" / "interpolator.yaml"


def yaml_limits_mm() -> dict[str, float]:
    """The Table 2 defaults straight from the params file (not copied into the tests)."""
    with open(CONFIG_YAML, encoding="utf-8") as fh:
        return yaml.safe_load(fh)["/**"]["ros__parameters"]["limits"]


def base_doc() -> dict:
    """A valid cubic document with 8 planar points and explicit knots."""
    return {
        "id": "base",
        "units": "mm",
        "degree": 3,
        "control_points": [[0, 0], [1, 2], [3, 3], [4, 1], [6, 0], [7, 2], [9, 3], [10, 0]],
        "weights": [1, 1, 1, 1, 1, 1, 1, 1],
        "knots": [0, 0, 0, 0, 0.2, 0.4, 0.6, 0.8, 1, 1, 1, 1],
        "limits": {"feedrate": 50.0},
    }


# --------------------------------------------------------------------------------------
# Rejections: one case per rule
# --------------------------------------------------------------------------------------
def _set(path, value):
    """Mutation setting doc[path...] = value (path items are keys/indices)."""
    def mutate(doc):
        node = doc
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return mutate


def _del(key):
    def mutate(doc):
        del doc[key]
    return mutate


def _knots(values):
    return _set(["knots"], values)


# (id, mutation, expected field, substring of the reason, rendered offending value or None)
REJECTIONS = [
    ("missing units", _del("units"), "units", "required", None),
    ("bad units value", _set(["units"], "inch"), "units", 'must be "mm" or "m"', '"inch"'),
    ("units wrong case", _set(["units"], "MM"), "units", 'must be "mm" or "m"', '"MM"'),
    ("units not a string", _set(["units"], 1), "units", 'must be "mm" or "m"', "1"),
    ("missing degree", _del("degree"), "degree", "required", None),
    ("degree 0", _set(["degree"], 0), "degree", "must be >= 1", "0"),
    ("degree negative", _set(["degree"], -2), "degree", "must be >= 1", "-2"),
    ("degree string", _set(["degree"], "3"), "degree", "must be an integer", '"3"'),
    ("degree bool", _set(["degree"], True), "degree", "must be an integer", "true"),
    ("degree 2.5", _set(["degree"], 2.5), "degree", "must be an integer", "2.5"),
    ("degree 3.0", _set(["degree"], 3.0), "degree", "must be an integer", "3.0"),
    ("missing control_points", _del("control_points"), "control_points", "required", None),
    ("control_points not a list", _set(["control_points"], "0,0 1,1"), "control_points",
     "must be an array", '"0,0 1,1"'),
    ("control_points object", _set(["control_points"], {"x": [0, 1]}), "control_points",
     "must be an array", None),
    ("point not a list", _set(["control_points", 2], 3.0), "control_points[2]",
     "must be a point", "3.0"),
    ("point of length 4", _set(["control_points", 3], [1, 2, 3, 4]), "control_points[3]",
     "[x, y] or [x, y, z]", "[1, 2, 3, 4]"),
    ("point of length 1", _set(["control_points", 0], [1]), "control_points[0]",
     "[x, y] or [x, y, z]", "[1]"),
    ("point nested too deep", _set(["control_points", 1], [[1, 2], [3, 4]]),
     "control_points[1][0]", "must be a number", "[1, 2]"),
    ("mixed 2D/3D", _set(["control_points", 5], [7, 2, 0]), "control_points[5]",
     "same dimension as control_points[0] (2 coordinates)", "[7, 2, 0]"),
    ("coordinate NaN", _set(["control_points", 3, 1], float("nan")), "control_points[3][1]",
     "must be finite", "NaN"),
    ("coordinate inf", _set(["control_points", 1, 0], float("inf")), "control_points[1][0]",
     "must be finite", "Infinity"),
    ("coordinate -inf", _set(["control_points", 6, 1], float("-inf")), "control_points[6][1]",
     "must be finite", "-Infinity"),
    ("coordinate string", _set(["control_points", 3, 1], "1.0"), "control_points[3][1]",
     "must be a number", '"1.0"'),
    ("coordinate bool", _set(["control_points", 2, 0], False), "control_points[2][0]",
     "must be a number", "false"),
    ("coordinate null", _set(["control_points", 4, 1], None), "control_points[4][1]",
     "must be a number", "null"),
    ("too few points", _set(["control_points"], [[0, 0], [1, 1], [2, 0]]), "control_points",
     "at least degree + 1 = 4 points", None),
    ("no points", _set(["control_points"], []), "control_points",
     "at least degree + 1 = 4 points", None),
    ("zero-length curve", _set(["control_points"], [[2.5, 1.0]] * 8), "control_points",
     "zero-length curve", None),
    ("weights not a list", _set(["weights"], 1.0), "weights", "must be an array", "1.0"),
    ("weights wrong length", _set(["weights"], [1] * 7), "weights",
     "one entry per control point (8), got 7", None),
    ("weight 0", _set(["weights", 2], 0), "weights[2]", "must be > 0", "0"),
    ("weight negative", _set(["weights", 2], -1.0), "weights[2]", "must be > 0", "-1.0"),
    ("weight NaN", _set(["weights", 4], float("nan")), "weights[4]", "must be finite", "NaN"),
    ("weight inf", _set(["weights", 4], float("inf")), "weights[4]", "must be finite",
     "Infinity"),
    ("weight string", _set(["weights", 0], "1"), "weights[0]", "must be a number", '"1"'),
    ("knots not a list", _knots("uniform"), "knots", "must be an array", '"uniform"'),
    ("knots wrong length", _knots([0, 0, 0, 0, 0.5, 1, 1, 1, 1]), "knots",
     "8 + 3 + 1 = 12 entries, got 9", None),
    ("decreasing knots", _knots([0, 0, 0, 0, 0.2, 0.6, 0.4, 0.8, 1, 1, 1, 1]), "knots[6]",
     "must be non-decreasing", "0.4"),
    ("unclamped start", _knots([0, 0, 0, 0.1, 0.2, 0.4, 0.6, 0.8, 1, 1, 1, 1]), "knots",
     "first degree + 1 = 4 knots must be equal", "[0.0, 0.0, 0.0, 0.1]"),
    ("unclamped end", _knots([0, 0, 0, 0, 0.2, 0.4, 0.6, 0.8, 0.9, 1, 1, 1]), "knots",
     "last degree + 1 = 4 knots must be equal", "[0.9, 1.0, 1.0, 1.0]"),
    ("start multiplicity > degree + 1", _knots([0, 0, 0, 0, 0, 0.4, 0.6, 0.8, 1, 1, 1, 1]),
     "knots", "start value 0.0 must have multiplicity exactly degree + 1 = 4", "5"),
    ("end multiplicity > degree + 1", _knots([0, 0, 0, 0, 0.2, 0.4, 0.6, 1, 1, 1, 1, 1]),
     "knots", "end value 1.0 must have multiplicity exactly degree + 1 = 4", "5"),
    ("interior multiplicity > degree", _knots([0, 0, 0, 0, 0.5, 0.5, 0.5, 0.5, 1, 1, 1, 1]),
     "knots", "interior knot 0.5 must have multiplicity <= degree = 3", "4"),
    ("knots all equal", _knots([0.5] * 12), "knots", "non-empty range", None),
    ("knots NaN", _knots([0, 0, 0, 0, float("nan"), 0.4, 0.6, 0.8, 1, 1, 1, 1]), "knots[4]",
     "must be finite", "NaN"),
    ("knots inf", _knots([0, 0, 0, 0, 0.2, 0.4, 0.6, 0.8] + [float("inf")] * 4), "knots[8]",
     "must be finite", "Infinity"),
    ("knot string", _knots([0, 0, 0, 0, "0.2", 0.4, 0.6, 0.8, 1, 1, 1, 1]), "knots[4]",
     "must be a number", '"0.2"'),
    ("limits not an object", _set(["limits"], [100.0]), "limits", "must be an object",
     "[100.0]"),
    ("unknown limit key", _set(["limits", "speed"], 10.0), "limits.speed",
     "unknown key", None),
    ("limit zero", _set(["limits", "max_jerk"], 0), "limits.max_jerk", "must be > 0", "0"),
    ("limit negative", _set(["limits", "max_jerk"], -5.0), "limits.max_jerk", "must be > 0",
     "-5.0"),
    ("limit NaN", _set(["limits", "chord_error"], float("nan")), "limits.chord_error",
     "must be finite", "NaN"),
    ("limit inf", _set(["limits", "period"], float("inf")), "limits.period",
     "must be finite", "Infinity"),
    ("limit string", _set(["limits", "feedrate"], "fast"), "limits.feedrate",
     "must be a number", '"fast"'),
    ("limit bool", _set(["limits", "feedrate"], True), "limits.feedrate",
     "must be a number", "true"),
    ("unknown top-level key", _set(["colour"], "red"), "colour", "unknown key", None),
    ("id not a string", _set(["id"], 42), "id", "must be a string", "42"),
]


@pytest.mark.parametrize("mutate, field, reason, rendered",
                         [r[1:] for r in REJECTIONS], ids=[r[0] for r in REJECTIONS])
def test_rejection(mutate, field, reason, rendered):
    doc = base_doc()
    mutate(doc)
    with pytest.raises(DocumentError) as info:
        parse_document(doc, default_limits)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.field == field
    assert reason in err.reason
    message = str(err)
    assert message.startswith(f"{field}: ")
    assert reason in message
    if rendered is not None:
        assert f"got {rendered}" in message
    assert "\n" not in message


@pytest.mark.parametrize("mutate, field, reason, rendered",
                         [r[1:] for r in REJECTIONS], ids=[r[0] for r in REJECTIONS])
def test_rejection_from_json_text(mutate, field, reason, rendered):
    """The same rules apply to JSON text (NaN/Infinity literals reach the field checks)."""
    doc = base_doc()
    mutate(doc)
    with pytest.raises(DocumentError) as info:
        parse_document(json.dumps(doc), default_limits)
    assert info.value.field == field
    assert reason in str(info.value)


def test_message_example_from_the_brief():
    doc = base_doc()
    doc["weights"][2] = -1.0
    with pytest.raises(DocumentError) as info:
        parse_document(doc, default_limits)
    assert str(info.value) == "weights[2]: must be > 0, got -1.0"
    assert info.value.field == "weights[2]"
    assert info.value.reason == "must be > 0"
    assert info.value.value == -1.0


def test_unknown_key_suggests_close_match():
    doc = base_doc()
    doc["unit"] = doc.pop("units")
    with pytest.raises(DocumentError) as info:
        parse_document(doc, default_limits)
    assert info.value.field == "unit"  # reported before "units is missing"
    assert "did you mean 'units'?" in str(info.value)


@pytest.mark.parametrize(
    "source, reason",
    [
        ('{"units": "mm", "degree": 3,', "is not valid JSON"),
        ("", "is not valid JSON"),
        ("{'units': 'mm'}", "is not valid JSON"),
        ('[1, 2, 3]', "must be a JSON object"),
        ('"just a string"', "must be a JSON object"),
        ('{"units": "mm", "units": "m"}', "duplicate key"),
        (b'{"units": "mm\xff"}', "not valid UTF-8"),
        (42, "must be a JSON object"),
    ],
    ids=["truncated", "empty", "single quotes", "array", "string", "duplicate key",
         "bad utf-8", "not a document"],
)
def test_invalid_json(source, reason):
    with pytest.raises(DocumentError) as info:
        parse_document(source, default_limits)
    assert info.value.field == "<document>"
    assert str(info.value).startswith("<document>: ")
    assert reason in str(info.value)


def test_syntax_error_names_position():
    with pytest.raises(DocumentError, match=r"line 2 column \d+"):
        parse_document('{"units": "mm",\n "degree": }', default_limits)


def test_error_pickles():
    err = DocumentError("weights[2]", "must be > 0", -1.0)
    again = pickle.loads(pickle.dumps(err))
    assert (again.field, again.reason, again.value, str(again)) == (
        err.field, err.reason, err.value, str(err))
    bare = pickle.loads(pickle.dumps(DocumentError("units", "is required")))
    assert str(bare) == "units: is required" and not bare.has_value


def test_long_values_are_truncated_in_messages():
    doc = base_doc()
    doc["control_points"][0] = list(range(100))
    with pytest.raises(DocumentError) as info:
        parse_document(doc, default_limits)
    assert info.value.field == "control_points[0]"
    assert len(str(info.value)) < 200 and str(info.value).endswith("...")


def test_huge_integer_coordinate_is_rejected():
    doc = base_doc()
    doc["control_points"][1][0] = 10 ** 400
    with pytest.raises(DocumentError) as info:
        parse_document(doc, default_limits)
    assert info.value.field == "control_points[1][0]"
    assert "finite" in info.value.reason


# --------------------------------------------------------------------------------------
# Positive cases
# --------------------------------------------------------------------------------------
def test_butterfly_parses():
    doc = load_document(BUTTERFLY)
    raw = json.loads(BUTTERFLY.read_text())
    assert isinstance(doc, CurveDocument)
    assert doc.id == "butterfly" and doc.units == "mm" and doc.degree == 3
    assert doc.control_points.shape == (51, 2) and doc.control_points.dtype == np.float64
    assert doc.knots_given
    assert doc.knots.shape == (55,)
    np.testing.assert_array_equal(doc.knots, raw["knots"])
    np.testing.assert_array_equal(doc.weights, raw["weights"])
    np.testing.assert_array_equal(doc.control_points, raw["control_points"])
    assert doc.limits == Limits(**raw["limits"])
    assert doc.length_scale_to_m == 1e-3
    assert doc.dimension == 2 and doc.num_points == 51


def test_parse_accepts_str_bytes_and_dict_equally():
    text = BUTTERFLY.read_text()
    a, b, c = parse_document(text, default_limits), parse_document(text.encode(), default_limits), parse_document(json.loads(text), default_limits)
    for other in (b, c):
        np.testing.assert_array_equal(a.knots, other.knots)
        np.testing.assert_array_equal(a.control_points, other.control_points)


def test_parse_does_not_mutate_or_alias_input():
    doc = base_doc()
    snapshot = copy.deepcopy(doc)
    points = np.array(doc["control_points"], dtype=float)
    parsed = parse_document({**doc, "control_points": points}, default_limits)
    assert doc == snapshot
    points[0, 0] = 99.0
    assert parsed.control_points[0, 0] == 0.0


def test_arrays_are_read_only():
    doc = parse_document(base_doc(), default_limits)
    for array in (doc.control_points, doc.weights, doc.knots):
        assert not array.flags.writeable
        with pytest.raises(ValueError):
            array[0] = 1.0
        with pytest.raises(ValueError):
            array.flags.writeable = True
    with pytest.raises(AttributeError):
        doc.degree = 2  # frozen dataclass


def test_defaults_fill_missing_limits():
    defaults = yaml_limits_mm()
    doc = parse_document(base_doc(), default_limits)  # only feedrate given
    assert doc.limits.feedrate == 50.0
    for key in LIMIT_KEYS:
        if key != "feedrate":
            assert getattr(doc.limits, key) == pytest.approx(defaults[key], rel=0, abs=0)
    no_limits = base_doc()
    del no_limits["limits"]
    assert parse_document(no_limits, default_limits).limits == Limits(**defaults)
    assert default_limits("mm") == Limits(**defaults)


def test_metre_document_converts_defaults():
    defaults = yaml_limits_mm()
    doc = base_doc()
    doc["units"] = "m"
    doc["limits"] = {"max_jerk": 7.0}  # document limits are in document units: not converted
    parsed = parse_document(doc, default_limits)
    assert parsed.length_scale_to_m == 1.0
    assert parsed.limits.max_jerk == 7.0
    assert parsed.limits.period == defaults["period"]
    for key in ("feedrate", "max_tangential_acceleration", "max_centripetal_acceleration",
                "chord_error"):
        assert getattr(parsed.limits, key) == pytest.approx(defaults[key] * 1e-3, rel=1e-15)
    assert default_limits("m").max_jerk == pytest.approx(defaults["max_jerk"] * 1e-3)
    with pytest.raises(ValueError):
        default_limits("inch")


def test_all_limits_given_does_not_need_the_params_file(monkeypatch, tmp_path):
    monkeypatch.setenv(cfg.ENV_VAR, str(tmp_path))  # empty directory: no interpolator.yaml
    doc = base_doc()
    doc["limits"] = {key: 1.0 for key in LIMIT_KEYS}
    assert parse_document(doc, default_limits).limits == Limits(*([1.0] * 6))
    doc["limits"] = {"feedrate": 1.0}
    with pytest.raises(FileNotFoundError):
        parse_document(doc, default_limits)


def test_three_d_points():
    doc = base_doc()
    doc["control_points"] = [[x, y, 0.5 * i] for i, (x, y) in enumerate(doc["control_points"])]
    parsed = parse_document(doc, default_limits)
    assert parsed.control_points.shape == (8, 3) and parsed.dimension == 3
    np.testing.assert_array_equal(parsed.control_points[:, 2], 0.5 * np.arange(8))


def test_optional_keys_absent_or_null():
    for value in ("absent", None):
        doc = base_doc()
        for key in ("id", "weights", "knots", "limits"):
            if value == "absent":
                del doc[key]
            else:
                doc[key] = None
        parsed = parse_document(doc, default_limits)
        assert parsed.id is None
        np.testing.assert_array_equal(parsed.weights, np.ones(8))
        assert not parsed.knots_given
        np.testing.assert_array_equal(parsed.knots,
                                      chord_length_knots(doc["control_points"], 3))


def test_minimum_point_count_is_a_bezier():
    doc = {"units": "m", "degree": 3, "control_points": [[0, 0], [1, 1], [2, 1], [3, 0]]}
    parsed = parse_document(doc, default_limits)
    np.testing.assert_array_equal(parsed.knots, [0, 0, 0, 0, 1, 1, 1, 1])


def test_knot_vector_on_2_5_is_normalised():
    doc = base_doc()
    doc["knots"] = [2, 2, 2, 2, 2.75, 3.5, 3.5, 4.25, 5, 5, 5, 5]
    parsed = parse_document(doc, default_limits)
    assert parsed.knots_given
    np.testing.assert_allclose(parsed.knots, [0, 0, 0, 0, 0.25, 0.5, 0.5, 0.75, 1, 1, 1, 1],
                               rtol=0, atol=1e-15)
    assert parsed.knots[0] == 0.0 and parsed.knots[-1] == 1.0
    assert not parsed.knots.flags.writeable


def test_knots_already_on_unit_interval_are_kept_exactly():
    doc = base_doc()
    doc["knots"] = [0, 0, 0, 0, 0.1, 0.3, 0.7, 0.9, 1, 1, 1, 1]
    np.testing.assert_array_equal(parse_document(doc, default_limits).knots, doc["knots"])


def test_interior_multiplicity_equal_to_degree_is_allowed():
    doc = base_doc()
    doc["knots"] = [0, 0, 0, 0, 0.5, 0.5, 0.5, 0.8, 1, 1, 1, 1]
    assert parse_document(doc, default_limits).knots[5] == 0.5


def test_to_dict_round_trip():
    doc = load_document(BUTTERFLY)
    again = parse_document(json.dumps(doc.to_dict()), default_limits)
    np.testing.assert_array_equal(again.knots, doc.knots)
    np.testing.assert_array_equal(again.weights, doc.weights)
    np.testing.assert_array_equal(again.control_points, doc.control_points)
    assert again.limits == doc.limits and again.id == doc.id


def test_load_document_missing_file_raises_oserror(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_document(tmp_path / "nope.json")


# --------------------------------------------------------------------------------------
# Chord-length knots
# --------------------------------------------------------------------------------------
def test_generated_knots_reproduce_the_paper():
    raw = json.loads(BUTTERFLY.read_text())
    knots = chord_length_knots(raw["control_points"], raw["degree"])
    assert knots.shape == (55,)
    assert np.max(np.abs(knots - np.array(raw["knots"]))) <= 1e-6
    doc = dict(raw)
    del doc["knots"]
    parsed = parse_document(doc, default_limits)
    assert not parsed.knots_given
    assert np.max(np.abs(parsed.knots - np.array(raw["knots"]))) <= 1e-6


def test_degree_one_knots_are_the_chord_parameters():
    points = [[0, 0], [3, 0], [3, 4], [0, 4]]  # chords 3, 4, 3
    np.testing.assert_allclose(chord_length_knots(points, 1), [0, 0, 0.3, 0.7, 1, 1],
                               rtol=0, atol=1e-15)


def test_degree_two_knots_average_neighbouring_parameters():
    points = [[0, 0], [3, 0], [3, 4], [0, 4]]  # c = 0, .3, .7, 1; one interior knot
    np.testing.assert_allclose(chord_length_knots(points, 2), [0, 0, 0, 0.5, 1, 1, 1],
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
def test_coincident_points_give_strictly_valid_knots(degree):
    points = [[0, 0]] * 4 + [[1, 0], [1, 0], [1, 0], [1, 0], [2, 1]] + [[2, 1]] * 4
    with np.errstate(divide="raise", over="raise", invalid="raise"):
        knots = chord_length_knots(points, degree)
    _assert_valid_generated(knots, len(points), degree)
    doc = parse_document({"units": "mm", "degree": degree, "control_points": points}, default_limits)
    np.testing.assert_array_equal(doc.knots, knots)


def _assert_valid_generated(knots, count, degree):
    assert knots.shape == (count + degree + 1,)
    assert np.all(np.isfinite(knots))
    assert np.all(knots[: degree + 1] == 0.0) and np.all(knots[-(degree + 1):] == 1.0)
    interior = knots[degree + 1: -(degree + 1)]
    assert np.all(interior > 0.0) and np.all(interior < 1.0)
    assert np.all(np.diff(interior) > 0.0)  # strictly increasing: multiplicity 1 <= degree
    assert np.all(np.diff(knots) >= 0.0)


@settings(max_examples=300, deadline=None)
@given(
    degree=st.integers(1, 5),
    data=st.data(),
    dim=st.sampled_from([2, 3]),
    grid=st.booleans(),
)
def test_generated_knots_valid_for_random_points(degree, data, dim, grid):
    count = data.draw(st.integers(degree + 1, degree + 20), label="count")
    # grid=True: small integer grid, so coincident (consecutive) points are frequent
    coord = (st.integers(-2, 2).map(float) if grid
             else st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False))
    points = data.draw(st.lists(st.lists(coord, min_size=dim, max_size=dim),
                                min_size=count, max_size=count), label="points")
    assume(any(p != points[0] for p in points))
    with np.errstate(divide="raise", over="raise", invalid="raise"):
        knots = chord_length_knots(points, degree)
    _assert_valid_generated(knots, count, degree)
    # The generated vector also passes the validator for given knots.
    parsed = parse_document({"units": "m", "degree": degree, "control_points": points,
                             "knots": knots.tolist(), "limits": {k: 1.0 for k in LIMIT_KEYS}}, default_limits)
    np.testing.assert_array_equal(parsed.knots, knots)


def test_generated_knots_evaluate_with_geomdl():
    """Independent check: geomdl accepts the generated vector and the curve is clamped."""
    from geomdl import NURBS

    raw = json.loads(BUTTERFLY.read_text())
    doc = dict(raw)
    del doc["knots"]
    parsed = parse_document(doc, default_limits)
    curve = NURBS.Curve()
    curve.degree = parsed.degree
    curve.ctrlpts = parsed.control_points.tolist()
    curve.weights = parsed.weights.tolist()
    curve.knotvector = parsed.knots.tolist()
    np.testing.assert_allclose(curve.evaluate_single(0.0), parsed.control_points[0], atol=1e-9)
    np.testing.assert_allclose(curve.evaluate_single(1.0), parsed.control_points[-1], atol=1e-9)
    samples = np.array(curve.evaluate_list(np.linspace(0, 1, 201).tolist()))
    assert np.all(np.isfinite(samples))


@pytest.mark.parametrize(
    "points, expected",
    [
        ([[-1e308, 0], [1e308, 0], [1e308, 1e308]], [0, 0, 2 / 3, 1, 1]),  # diffs overflow
        ([[0, 0], [0, 1e-300], [1e-300, 1e-300]], [0, 0, 0.5, 1, 1]),      # squares underflow
    ],
    ids=["huge", "tiny"],
)
def test_chord_length_knots_extreme_magnitudes(points, expected):
    with np.errstate(divide="raise", over="raise", invalid="raise"):
        knots = chord_length_knots(points, 1)
        parsed = parse_document({"units": "m", "degree": 1, "control_points": points}, default_limits)
    np.testing.assert_allclose(knots, expected, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(parsed.knots, knots)


@pytest.mark.parametrize(
    "points, degree, match",
    [
        ([[0, 0], [1, 1]], 0, "degree"),
        ([[0, 0], [1, 1]], True, "degree"),
        ([[0, 0], [1, 1]], 2, "at least degree \\+ 1"),
        ([[1, 1], [1, 1], [1, 1]], 1, "coincide"),
        ([0, 1, 2], 1, "2-D"),
        ([[0, 0], [float("nan"), 1]], 1, "finite"),
    ],
)
def test_chord_length_knots_rejects_bad_arguments(points, degree, match):
    with pytest.raises(ValueError, match=match):
        chord_length_knots(points, degree)


# --------------------------------------------------------------------------------------
# Config locator
# --------------------------------------------------------------------------------------
def test_config_dir_from_source_tree(monkeypatch):
    monkeypatch.delenv(cfg.ENV_VAR, raising=False)
    assert cfg.config_dir() == ROOT / "config"


def test_config_dir_env_override(monkeypatch, tmp_path):
    params = yaml.safe_load(CONFIG_YAML.read_text())
    params["/**"]["ros__parameters"]["limits"]["feedrate"] = 12.5
    (tmp_path / "interpolator.yaml").write_text(yaml.safe_dump(params))
    monkeypatch.setenv(cfg.ENV_VAR, str(tmp_path))
    assert cfg.config_dir() == tmp_path.resolve()
    assert default_limits("mm").feedrate == 12.5
    assert default_limits("m").feedrate == pytest.approx(0.0125)


def test_config_dir_env_pointing_nowhere(monkeypatch, tmp_path):
    monkeypatch.setenv(cfg.ENV_VAR, str(tmp_path / "missing"))
    with pytest.raises(cfg.ConfigNotFoundError, match=cfg.ENV_VAR):
        cfg.config_dir()


def _fake_install(monkeypatch, tmp_path):
    """Pretend this module lives in <tmp>/prefix/lib/python3.x/site-packages (no checkout)."""
    monkeypatch.delenv(cfg.ENV_VAR, raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    prefix = tmp_path / "prefix"
    module = prefix / "lib" / "python3.12" / "site-packages" / "nurbs_interp_ros" / "config.py"
    monkeypatch.setattr(cfg, "__file__", str(module))
    monkeypatch.setattr(cfg.sys, "prefix", str(tmp_path / "venv"))
    return prefix


def test_config_dir_installed_next_to_module(monkeypatch, tmp_path):
    prefix = _fake_install(monkeypatch, tmp_path)
    share = prefix / "share" / "nurbs_interp_ros" / "config"
    share.mkdir(parents=True)
    assert cfg.config_dir() == share


def test_config_dir_sys_prefix(monkeypatch, tmp_path):
    _fake_install(monkeypatch, tmp_path)
    share = tmp_path / "venv" / "share" / "nurbs_interp_ros" / "config"
    share.mkdir(parents=True)
    assert cfg.config_dir() == share


def test_config_dir_ament_prefix_path(monkeypatch, tmp_path):
    _fake_install(monkeypatch, tmp_path)
    share = tmp_path / "ws" / "share" / "nurbs_interp_ros" / "config"
    share.mkdir(parents=True)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "ws"))
    assert cfg.config_dir() == share


def test_config_dir_nothing_found(monkeypatch, tmp_path):
    _fake_install(monkeypatch, tmp_path)
    with pytest.raises(cfg.ConfigNotFoundError, match=f"set {cfg.ENV_VAR}.*Searched: "):
        cfg.config_dir()


def test_load_params_flat_and_nested():
    params = cfg.load_params("interpolator.yaml")
    assert isinstance(params, dict)
    assert params["limits.feedrate"] == yaml_limits_mm()["feedrate"]
    assert "limits" not in params  # flattened, as ROS names the parameters
    assert params.section("limits") == yaml_limits_mm()
    assert params.nested()["limits"] == yaml_limits_mm()
    assert params["method"] == params.nested()["method"]
    with pytest.raises(KeyError):
        params.section("nope")


def test_load_params_node_merging(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"a": 1, "g": {"x": 1, "y": 2}}},
        "/talker": {"ros__parameters": {"g": {"y": 3}, "b": 4}},
    }))
    assert cfg.load_params(path) == {"a": 1, "g.x": 1, "g.y": 2}
    merged = cfg.load_params(path, "talker")
    assert merged == {"a": 1, "g.x": 1, "g.y": 3, "b": 4}
    assert merged.nested() == {"a": 1, "g": {"x": 1, "y": 3}, "b": 4}
    assert cfg.load_params(path, "/listener") == {"a": 1, "g.x": 1, "g.y": 2}
    (tmp_path / "q.yaml").write_text(yaml.safe_dump({"/talker": {"ros__parameters": {"a": 1}}}))
    with pytest.raises(cfg.ConfigError, match="no parameters"):
        cfg.load_params(tmp_path / "q.yaml")


def test_load_params_missing_file():
    with pytest.raises(cfg.ConfigNotFoundError):
        cfg.load_params("does_not_exist.yaml")


def test_flatten_unflatten_round_trip():
    nested = {"a": {"b": {"c": 1}, "d": [1, 2]}, "e": "x"}
    flat = cfg.flatten(nested)
    assert flat == {"a.b.c": 1, "a.d": [1, 2], "e": "x"}
    assert cfg.unflatten(flat) == nested


def test_bad_default_in_params_file(monkeypatch, tmp_path):
    params = yaml.safe_load(CONFIG_YAML.read_text())
    params["/**"]["ros__parameters"]["limits"]["max_jerk"] = -1.0
    (tmp_path / "interpolator.yaml").write_text(yaml.safe_dump(params))
    monkeypatch.setenv(cfg.ENV_VAR, str(tmp_path))
    with pytest.raises(cfg.ConfigError, match="limits.max_jerk"):
        default_limits("mm")


def test_butterfly_limits_equal_the_config_defaults():
    """The shipped example states Table 2 explicitly; it must agree with the params file."""
    raw = json.loads(BUTTERFLY.read_text())
    assert raw["limits"] == yaml_limits_mm()
    assert math.isclose(default_limits("mm").chord_error, raw["limits"]["chord_error"])


@pytest.mark.parametrize("text, expected", [
    ('{"id": "job-a", "degree": "three"}', "job-a"),   # invalid document, valid JSON: its id
    ('{"id": 7}', None),                              # not a string id
    ('[1, 2]', None),                                 # not an object
    ('{"id": "x", ', None),                           # not JSON
    ('[' * 100_000, None),                            # nested too deep for the parser
])
def test_sent_id_names_the_job_of_a_rejected_document(text, expected):
    from nurbs_interp_ros.core.document import sent_id
    assert sent_id(text) == expected


_POISON = st.sampled_from([float("nan"), float("inf"), True, False, "1.5", None, 10**309, [1.0], {"x": 1}])


@settings(max_examples=300, deadline=None)
@given(data=st.data(), dim=st.sampled_from([2, 3]), degree=st.integers(1, 3))
def test_the_fast_path_for_plain_number_arrays_parses_as_the_element_by_element_one(data, dim, degree):
    """core.document reads arrays of plain numbers at once (numpy); anything else goes element by
    element. Both give the same arrays, or the same error naming the same field: plain arrays,
    and plain arrays with one element made bad (a non-number, a bool, a numeric string, NaN, a
    huge integer, a nested array) or one point of another dimension."""
    from nurbs_interp_ros.core import document as D
    count = data.draw(st.integers(degree + 1, degree + 6), label="count")
    num = st.one_of(st.floats(-1e3, 1e3, allow_nan=False), st.integers(-10, 10))
    points = data.draw(st.lists(st.lists(num, min_size=dim, max_size=dim), min_size=count, max_size=count),
                       label="points")
    weights = data.draw(st.one_of(st.none(), st.lists(st.floats(0.1, 5.0), min_size=count, max_size=count)),
                        label="weights")
    where = data.draw(st.sampled_from(["none", "point", "weight", "dimension"]), label="where")
    if where == "point":
        points[data.draw(st.integers(0, count - 1))][data.draw(st.integers(0, dim - 1))] = data.draw(_POISON)
    elif where == "weight" and weights is not None:
        weights[data.draw(st.integers(0, count - 1))] = data.draw(st.one_of(_POISON, st.just(0.0), st.just(-1)))
    elif where == "dimension":
        points[data.draw(st.integers(0, count - 1))].append(1.0)
    raw = {"units": "mm", "degree": degree, "control_points": points,
           "limits": {k: 1.0 for k in LIMIT_KEYS}}
    if weights is not None:
        raw["weights"] = weights

    def parse():
        try:
            d = parse_document(copy.deepcopy(raw), default_limits)
            return ("ok", d.control_points.tolist(), d.weights.tolist(), d.knots.tolist())
        except DocumentError as exc:
            return ("error", str(exc))
    fast = parse()
    real = D._plain_floats
    D._plain_floats = lambda items, ndim: None         # the element-by-element parse only
    try:
        slow = parse()
    finally:
        D._plain_floats = real
    assert fast == slow
