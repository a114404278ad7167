"""Curve documents: parsing and validation of the JSON NURBS description (no file I/O).

Both the offline CLI and the ROS node accept the same document::

    {
      "id": "butterfly",                     # optional string (null = absent)
      "units": "mm",                         # required: "mm" or "m"
      "degree": 3,                           # required integer >= 1 (not a bool, not 3.0)
      "control_points": [[x, y], ...],       # required, all [x, y] or all [x, y, z]
      "weights": [1.0, ...],                 # optional, default all 1; finite, > 0
      "knots": [0, 0, 0, 0, ..., 1, 1, 1, 1],# optional, see below
      "limits": {"feedrate": 100.0, ...}     # optional, any subset; document units and s
    }

Rules (every violation raises :class:`DocumentError`):

* Unknown keys, at the top level and inside ``limits``, are rejected. An optional key whose
  value is ``null`` counts as absent.
* Numbers are JSON numbers (Python ``int``/``float``, numpy scalars accepted), never
  booleans or strings, and must be finite (``NaN``/``Infinity`` literals are parsed, then
  rejected with the field that holds them).
* ``control_points`` needs at least ``degree + 1`` points and must not be all equal
  (zero-length curve).
* ``knots``: length ``points + degree + 1``, finite, non-decreasing, clamped (the first
  ``degree + 1`` values equal and the last ``degree + 1`` equal, each end value with
  multiplicity *exactly* ``degree + 1``), interior multiplicity ``<= degree``. A knot vector
  whose range is not ``[0, 1]`` is **normalised** with ``(u - u0) / (u_end - u0)`` (the
  curve is unchanged by this affine reparametrisation); the ends are then exactly 0 and 1.
  Absent knots are generated with :func:`~nurbs_interp_ros.core.knots.chord_length_knots`
  (eq. 4); the knot rules live in :mod:`nurbs_interp_ros.core.knots`.
* ``limits`` keys are those of :class:`~nurbs_interp_ros.core.limits.Limits`; each finite and
  ``> 0``. Missing ones are taken from the ``defaults`` the caller passes (in mm and s, the
  package's come from ``config/interpolator.yaml`` through
  :func:`nurbs_interp_ros.config.default_limits`), converted to metres for ``"units": "m"``.

``DocumentError.field`` names the offending item: ``"units"``, ``"control_points[3][1]"``,
``"weights[2]"``, ``"knots[7]"`` (an element: type, finiteness, ordering), ``"knots"``
(the vector: length, clamping, multiplicity), ``"limits"``, ``"limits.max_jerk"``, an unknown
key by its own name (``"colour"``, ``"limits.speed"``) and ``"<document>"`` for the document
as a whole (JSON syntax, not an object, duplicate keys).
"""

from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from .errors import DocumentError, is_integer, is_number
from .knots import chord_length_knots, readonly, unit_knots
from .limits import LIMIT_KEYS, UNITS, Limits

__all__ = [
    "CurveDocument",
    "DocumentError",
    "LIMIT_KEYS",
    "Limits",
    "TOP_LEVEL_KEYS",
    "UNITS",
    "chord_length_knots",
    "parse_document",
    "sent_id",
]

TOP_LEVEL_KEYS = ("id", "units", "degree", "control_points", "weights", "knots", "limits")
#: The limits a document leaves out: a :class:`Limits` in mm and s, or a function returning one
#: (called only when the document does leave one out).
DefaultLimits = Limits | Callable[[], Limits]


@dataclass(frozen=True, eq=False)
class CurveDocument:
    """A validated curve document. Arrays are float64 and read-only.

    ``eq=False``: documents compare by identity (element-wise array comparison has no single
    truth value).
    """

    id: str | None
    units: str
    degree: int
    control_points: np.ndarray  # (n + 1, dim), dim in {2, 3}
    weights: np.ndarray         # (n + 1,)
    knots: np.ndarray           # (n + degree + 2,), clamped, on [0, 1]
    knots_given: bool
    limits: Limits

    @property
    def length_scale_to_m(self) -> float:
        """Metres per document length unit: 1e-3 for ``"mm"``, 1.0 for ``"m"``."""
        return UNITS[self.units]

    @property
    def dimension(self) -> int:
        return int(self.control_points.shape[1])

    @property
    def num_points(self) -> int:
        return int(self.control_points.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; ``parse_document(doc.to_dict(), defaults)`` reproduces the document."""
        out: dict[str, Any] = {}
        if self.id is not None:
            out["id"] = self.id
        out.update(
            units=self.units,
            degree=self.degree,
            control_points=self.control_points.tolist(),
            weights=self.weights.tolist(),
            knots=self.knots.tolist(),
            limits=self.limits.as_dict(),
        )
        return out


def _number(value: Any, field: str) -> float:
    if not is_number(value):
        raise DocumentError(field, "must be a number", value, show_type=True)
    try:
        out = float(value)
    except OverflowError:  # a JSON integer too large for a float
        raise DocumentError(field, "must be finite (too large for a float)", value) from None
    if not math.isfinite(out):
        raise DocumentError(field, "must be finite", value)
    return out


_PLAIN_NUMBERS = frozenset({float, int})


def _plain_floats(items: Any, ndim: int) -> np.ndarray | None:
    """``items`` as a float array when it is a JSON array of plain numbers (``ndim`` 1) or of
    equally long arrays of 2 or 3 plain numbers (``ndim`` 2), all finite; else None, and the
    element-by-element parse finds and names what is wrong. Plain: type float or int (not bool,
    str, ...), checked before numpy converts, since numpy would also take "1.5" or True."""
    if not isinstance(items, list) or not items:
        return None
    if ndim == 1:
        if not {type(x) for x in items} <= _PLAIN_NUMBERS:
            return None
    else:
        if {type(p) for p in items} != {list} or len({len(p) for p in items}) != 1 or len(items[0]) not in (2, 3):
            return None
        if not {type(x) for p in items for x in p} <= _PLAIN_NUMBERS:
            return None
    try:
        out = np.array(items, dtype=np.float64)
    except (OverflowError, ValueError, TypeError):
        return None
    if out.ndim != ndim or not np.all(np.isfinite(out)):
        return None
    return out


def _as_list(value: Any, field: str, what: str) -> list:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if not isinstance(value, (list, tuple)):
        raise DocumentError(field, f"must be {what}", value, show_type=True)
    return list(value)


# A curve document larger than this is refused before parsing (a 10,000-point curve is ~0.5 MB).
MAX_DOCUMENT_CHARS = 16 * 1024 * 1024


def _decode(source: Any) -> Any:
    if isinstance(source, (bytes, bytearray, memoryview)):
        try:
            source = bytes(source).decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise DocumentError("<document>", f"is not valid UTF-8 ({exc.reason} at byte "
                                f"{exc.start})") from None
    if isinstance(source, str):
        def no_duplicates(pairs):
            seen: dict[str, Any] = {}
            for key, value in pairs:
                if key in seen:
                    raise DocumentError("<document>", "has a duplicate key", key)
                seen[key] = value
            return seen

        if len(source) > MAX_DOCUMENT_CHARS:
            raise DocumentError("<document>", f"is too large ({len(source)} characters, at most "
                                f"{MAX_DOCUMENT_CHARS})")
        try:
            return json.loads(source, object_pairs_hook=no_duplicates)
        except json.JSONDecodeError as exc:
            raise DocumentError(
                "<document>",
                f"is not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})",
            ) from None
        except RecursionError:
            raise DocumentError("<document>", "is nested too deeply to parse") from None
        except ValueError as exc:          # e.g. an integer literal over Python's digit limit
            raise DocumentError("<document>", f"is not acceptable JSON ({exc})") from None
    return source


def _check_keys(mapping: Mapping, allowed: tuple[str, ...], prefix: str) -> None:
    for key in mapping:
        if not isinstance(key, str) or key not in allowed:
            hint = difflib.get_close_matches(str(key), allowed, n=1)
            reason = "unknown key"
            reason += f" (did you mean {hint[0]!r}?)" if hint else ""
            reason += "; allowed: " + ", ".join(allowed)
            raise DocumentError(f"{prefix}{key}", reason)


def _parse_points(raw: Any, degree: int) -> np.ndarray:
    field = "control_points"
    fast = _plain_floats(raw, 2)
    if fast is not None and len(fast) >= degree + 1 and not np.all(fast == fast[0]):
        return fast
    points = _as_list(raw, field, "an array of [x, y] or [x, y, z] points")
    rows: list[list[float]] = []
    dim = None
    for i, point in enumerate(points):
        pf = f"{field}[{i}]"
        coords = _as_list(point, pf, "a point [x, y] or [x, y, z]")
        if len(coords) not in (2, 3):
            raise DocumentError(pf, "must be a point [x, y] or [x, y, z]", point)
        if dim is None:
            dim = len(coords)
        elif len(coords) != dim:
            raise DocumentError(
                pf, f"must have the same dimension as {field}[0] ({dim} coordinates)", point
            )
        rows.append([_number(x, f"{pf}[{k}]") for k, x in enumerate(coords)])
    if len(rows) < degree + 1:
        raise DocumentError(
            field,
            f"needs at least degree + 1 = {degree + 1} points for degree {degree}, "
            f"got {len(rows)}",
        )
    array = np.array(rows, dtype=np.float64)
    if np.all(array == array[0]):
        raise DocumentError(field, "must not all be equal (zero-length curve)")
    return array


def _parse_weights(raw: Any, count: int) -> np.ndarray:
    if raw is None:
        return np.ones(count)
    fast = _plain_floats(raw, 1)
    if fast is not None and len(fast) == count and np.all(fast > 0):
        return fast
    items = _as_list(raw, "weights", "an array of numbers")
    if len(items) != count:
        raise DocumentError(
            "weights", f"must have one entry per control point ({count}), got {len(items)}"
        )
    out = np.empty(count)
    for i, w in enumerate(items):
        value = _number(w, f"weights[{i}]")
        if not value > 0:
            raise DocumentError(f"weights[{i}]", "must be > 0", w)
        out[i] = value
    return out


def _parse_knots(raw: Any, count: int, degree: int) -> np.ndarray:
    items = _as_list(raw, "knots", "an array of numbers")
    expected = count + degree + 1
    if len(items) != expected:
        raise DocumentError(
            "knots",
            f"must have points + degree + 1 = {count} + {degree} + 1 = {expected} entries, "
            f"got {len(items)}",
        )
    fast = _plain_floats(items, 1)
    if fast is None:
        fast = np.array([_number(u, f"knots[{i}]") for i, u in enumerate(items)])
    return unit_knots(fast, degree)


def _parse_limits(raw: Any, units: str, defaults: DefaultLimits) -> Limits:
    if raw is None:
        raw = {}
    elif not isinstance(raw, Mapping):
        raise DocumentError("limits", "must be an object", raw, show_type=True)
    _check_keys(raw, LIMIT_KEYS, "limits.")
    values: dict[str, float] = {}
    for key, value in raw.items():
        field = f"limits.{key}"
        number = _number(value, field)
        if not number > 0:
            raise DocumentError(field, "must be > 0", value)
        values[key] = number
    if len(values) < len(LIMIT_KEYS):  # ask for the defaults only when something is missing
        mm = defaults() if callable(defaults) else defaults
        if not isinstance(mm, Limits):
            raise TypeError(f"defaults must be a Limits (mm, s), got {type(mm).__name__}")
        values = {**mm.in_units("mm", units).as_dict(), **values}
    return Limits(**values)


def parse_document(source: Any, defaults: DefaultLimits) -> CurveDocument:
    """Validate a curve document given as a ``dict`` or as JSON ``str``/``bytes``.

    ``defaults`` fill the limits the document does not give: a :class:`Limits` in mm and s (or a
    function returning one, called only then), converted to the document's units. The package's
    defaults are :func:`nurbs_interp_ros.config.default_limits`.

    Raises :class:`DocumentError` on the first violation (see the module docstring). JSON
    syntax errors, invalid UTF-8, duplicate keys and a non-object top level have
    ``field == "<document>"``.
    """
    doc = _decode(source)
    if not isinstance(doc, Mapping):
        raise DocumentError("<document>", "must be a JSON object", doc, show_type=True)
    _check_keys(doc, TOP_LEVEL_KEYS, "")

    doc_id = doc.get("id")
    if doc_id is not None and not isinstance(doc_id, str):
        raise DocumentError("id", "must be a string", doc_id, show_type=True)

    if "units" not in doc:
        raise DocumentError("units", "is required (\"mm\" or \"m\")")
    units = doc["units"]
    if not isinstance(units, str) or units not in UNITS:
        raise DocumentError("units", "must be \"mm\" or \"m\"", units)

    if "degree" not in doc:
        raise DocumentError("degree", "is required (an integer >= 1)")
    degree = doc["degree"]
    if not is_integer(degree):
        raise DocumentError("degree", "must be an integer", degree, show_type=True)
    if degree < 1:
        raise DocumentError("degree", "must be >= 1", degree)
    degree = int(degree)

    if "control_points" not in doc:
        raise DocumentError("control_points", "is required")
    points = _parse_points(doc["control_points"], degree)
    count = points.shape[0]

    weights = _parse_weights(doc.get("weights"), count)

    raw_knots = doc.get("knots")
    knots_given = raw_knots is not None
    if knots_given:
        knots = _parse_knots(raw_knots, count, degree)
    else:
        try:
            knots = chord_length_knots(points, degree)
        except ValueError as exc:  # only reachable through denormal-range coordinates
            raise DocumentError("control_points", f"cannot be parametrised ({exc})") from None

    limits = _parse_limits(doc.get("limits"), units, defaults)

    return CurveDocument(
        id=doc_id,
        units=units,
        degree=degree,
        control_points=readonly(points),
        weights=readonly(weights),
        knots=readonly(knots),
        knots_given=knots_given,
        limits=limits,
    )


def sent_id(source: str | bytes) -> str | None:
    """The string ``id`` of a document that failed validation, where its JSON has one (so its
    rejection can name the job the sender meant), else None."""
    try:
        raw = json.loads(source)
    except (ValueError, RecursionError):
        return None
    return raw.get("id") if isinstance(raw, dict) and isinstance(raw.get("id"), str) else None
