"""NURBS curve evaluation: C(u), C'(u), C''(u) and curvature for arrays of u (paper eqs. 1-12).

The curve is validated once at construction; evaluation is then vectorised. At construction the
homogeneous curve A(u) = sum N_ip w_i P_i, B(u) = sum N_ip w_i (eqs. 5-7) is converted, span by
span, into local Taylor coefficients computed from the exact B-spline basis derivatives
(Piegl & Tiller, A2.3, equivalent to the derivative control points of eqs. 10-11). Evaluating is a
Horner scheme per span; the rational derivatives follow eqs. 8-9 and the curvature eq. 12.
"""
from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np

__all__ = ["NurbsCurve", "CurveError"]

# Evaluations of more points than this are done in pieces of this size (temporaries that fit
# the CPU caches make large evaluations ~1.5x faster).
EVAL_CHUNK = 8192


class CurveError(ValueError):
    """A curve definition is invalid; ``field`` names the offending field."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


def _span_basis_derivatives(spans: np.ndarray, knots: np.ndarray, degree: int) -> np.ndarray:
    """Non-zero basis functions N_{span-p..span, p} and their derivatives up to order p at
    u = knots[span], for every span at once: Piegl & Tiller, The NURBS Book, algorithm A2.3
    (Cox-de Boor, eqs. 2-3), the same operations in the same order elementwise over the spans.

    Returns an array (S, degree + 1, degree + 1).
    """
    p, order, n = degree, degree, spans.size
    u = knots[spans]
    ndu = np.zeros((p + 1, p + 1, n))
    left = np.zeros((p + 1, n))
    right = np.zeros((p + 1, n))
    ndu[0, 0] = 1.0
    for j in range(1, p + 1):
        left[j] = u - knots[spans + 1 - j]
        right[j] = knots[spans + j] - u
        saved = np.zeros(n)
        for r in range(j):
            ndu[j, r] = right[r + 1] + left[j - r]
            temp = ndu[r, j - 1] / ndu[j, r]
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved
    ders = np.zeros((order + 1, p + 1, n))
    ders[0] = ndu[:, p]
    a = np.zeros((2, p + 1, n))
    for r in range(p + 1):
        s1, s2 = 0, 1
        a[0, 0] = 1.0
        for k in range(1, order + 1):
            d = np.zeros(n)
            rk, pk = r - k, p - k
            if r >= k:
                a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                d = a[s2, 0] * ndu[rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                d = d + a[s2, j] * ndu[rk + j, pk]
            if r <= pk:
                a[s2, k] = -a[s1, k - 1] / ndu[pk + 1, r]
                d = d + a[s2, k] * ndu[r, pk]
            ders[k, r] = d
            s1, s2 = s2, s1
    fac = p
    for k in range(1, order + 1):
        ders[k] *= fac
        fac *= p - k
    return np.ascontiguousarray(np.moveaxis(ders, 2, 0))


def _check_array(name: str, value, ndim: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CurveError(name, f"must be numeric, got {value!r}") from exc
    if arr.ndim != ndim:
        raise CurveError(name, f"must be a {ndim}-D array, got shape {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        idx = "".join(f"[{i}]" for i in bad[0])
        raise CurveError(f"{name}{idx}", f"must be finite, got {arr[tuple(bad[0])]}")
    return arr


@dataclass(frozen=True, eq=False)
class NurbsCurve:
    """A clamped NURBS curve of any degree in 2-D or 3-D, parameter u in [0, 1].

    ``curve(u, nu)`` returns the nu-th derivative (nu = 0, 1, 2, ... <= degree) with shape
    (len(u), dim), like ``scipy.interpolate.BSpline(t, c, k)(x, nu)``.
    """

    degree: int
    control_points: np.ndarray
    weights: np.ndarray
    knots: np.ndarray

    def __post_init__(self):
        p = self.degree
        if isinstance(p, bool) or not isinstance(p, (int, np.integer)) or p < 1:
            raise CurveError("degree", f"must be an integer >= 1, got {p!r}")
        pts = _check_array("control_points", self.control_points, 2)
        if pts.shape[1] not in (2, 3):
            raise CurveError("control_points", f"points must have 2 or 3 coordinates, got {pts.shape[1]}")
        n_pts = pts.shape[0]
        if n_pts < p + 1:
            raise CurveError("control_points", f"degree {p} needs at least {p + 1} points, got {n_pts}")
        w = np.ones(n_pts) if self.weights is None else _check_array("weights", self.weights, 1)
        if w.shape[0] != n_pts:
            raise CurveError("weights", f"needs {n_pts} entries (one per point), got {w.shape[0]}")
        if np.any(w <= 0):
            i = int(np.argmax(w <= 0))
            raise CurveError(f"weights[{i}]", f"must be > 0, got {w[i]}")
        U = _check_array("knots", self.knots, 1)
        if U.shape[0] != n_pts + p + 1:
            raise CurveError("knots", f"needs {n_pts + p + 1} entries (points + degree + 1), got {U.shape[0]}")
        if np.any(np.diff(U) < 0):
            i = int(np.argmax(np.diff(U) < 0))
            raise CurveError("knots", f"must be non-decreasing, knots[{i + 1}] = {U[i + 1]} < knots[{i}] = {U[i]}")
        if not (np.all(U[: p + 1] == U[0]) and np.all(U[-p - 1:] == U[-1])):
            raise CurveError("knots", f"must be clamped ({p + 1} equal knots at each end)")
        if U[0] != 0.0 or U[-1] != 1.0:
            raise CurveError("knots", f"must run from 0 to 1, got {U[0]} .. {U[-1]}")
        for name, arr in (("control_points", pts), ("weights", w), ("knots", U)):
            arr = np.array(arr, dtype=float)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "degree", int(p))
        self._build_spans()

    # -- construction -------------------------------------------------------------------------
    def _build_spans(self) -> None:
        p, U = self.degree, self.knots
        homog = np.hstack([self.control_points * self.weights[:, None], self.weights[:, None]])
        spans = np.array([i for i in range(p, len(U) - p - 1) if U[i] < U[i + 1]], dtype=np.intp)
        ders = _span_basis_derivatives(spans, U, p)          # (S, p + 1, p + 1), as A2.3 per span
        local = np.matmul(ders, homog[spans[:, None] + np.arange(-p, 1)[None, :]])   # A^(k), B^(k)(u_i)
        coeffs = local / np.array([factorial(m) for m in range(p + 1)])[None, :, None]
        starts = U[spans]
        # Horner tables per derivative order m: _horner[m][k - m] = c_k k!/(k-m)!, each (S, dim+1)
        # contiguous, so a gather by span index gives contiguous rows.
        horner = tuple(np.ascontiguousarray(
            np.stack([coeffs[:, k] * (factorial(k) / factorial(k - m)) for k in range(m, p + 1)]))
            for m in range(p + 1))
        for arr in (starts, coeffs, *horner):
            arr.flags.writeable = False
        object.__setattr__(self, "_span_start", starts)
        object.__setattr__(self, "_coeffs", coeffs)
        object.__setattr__(self, "_horner", horner)

    @property
    def dim(self) -> int:
        return self.control_points.shape[1]

    @property
    def span_breaks(self) -> np.ndarray:
        """Distinct knot values 0 = u_a < ... < u_b = 1 (boundaries of the non-empty spans)."""
        return np.append(self._span_start, 1.0)

    # -- evaluation ---------------------------------------------------------------------------
    def _homogeneous(self, u: np.ndarray, order: int, from_left: bool = False) -> np.ndarray:
        """A^(k)(u), B^(k)(u) for k = 0..order; shape (order + 1, N, dim + 1).

        At a knot the span to its right is used (right-continuous derivatives), or with
        ``from_left`` the span ending there (left limits).
        """
        idx = np.searchsorted(self._span_start, u, side="left" if from_left else "right") - 1
        # (ufuncs and ndarray methods, not np.clip / np.take: their Python wrappers cost more
        # than the work on the few points an arc-length quadrature or a re-timing asks for)
        np.minimum(idx, len(self._span_start) - 1, out=idx)
        np.maximum(idx, 0, out=idx)
        tau = (u - self._span_start.take(idx))[:, None]
        p = self.degree
        out = np.zeros((order + 1, u.shape[0], self._coeffs.shape[2]))
        for m in range(min(order, p) + 1):
            # d^m/dtau^m sum_k c_k tau^k = sum_{k>=m} c_k k!/(k-m)! tau^(k-m), by Horner.
            table = self._horner[m]
            acc = out[m]
            table[-1].take(idx, axis=0, out=acc)
            for row in table[-2::-1]:
                acc *= tau
                acc += row.take(idx, axis=0)
        return out

    def derivatives(self, u, order: int = 2, extrapolate: bool = False,
                    from_left: bool = False) -> np.ndarray:
        """C and its derivatives up to ``order`` at u: shape (order + 1, N, dim) (eqs. 7-9).

        u outside [0, 1] raises unless ``extrapolate`` (then the end spans' polynomials continue).
        Derivatives are right-continuous at knots; ``from_left`` gives the left limits.
        """
        u = np.atleast_1d(np.asarray(u, dtype=float))
        if u.ndim != 1:
            u = u.ravel()
        if not extrapolate and not _within_unit(u):
            bad = u[(u < 0) | (u > 1) | np.isnan(u)][0]
            raise ValueError(f"u: must lie in [0, 1], got {bad}")
        if u.size > EVAL_CHUNK:                 # cache-sized pieces: ~1.5x faster on large N
            return np.concatenate([self.derivatives(u[i:i + EVAL_CHUNK], order, True, from_left)
                                   for i in range(0, u.size, EVAL_CHUNK)], axis=1)
        h = self._homogeneous(u, order, from_left)
        A, B = h[..., :-1], h[..., -1:]
        C = np.empty_like(A)
        inv_b = 1.0 / B[0]
        # Leibniz rule for C = A / B: C^(k) = (A^(k) - sum_{i=1..k} binom(k,i) B^(i) C^(k-i)) / B
        # (eqs. 8-9 for k = 1, 2).
        for k in range(order + 1):
            acc = C[k]
            np.copyto(acc, A[k])
            for i in range(1, k + 1):
                acc -= (_binom(k, i) * B[i]) * C[k - i]
            acc *= inv_b
        return C

    def __call__(self, u, nu: int = 0, extrapolate: bool = False) -> np.ndarray:
        return self.derivatives(u, nu, extrapolate)[nu]

    def speed(self, u, extrapolate: bool = False) -> np.ndarray:
        """Parametric speed |C'(u)| = ds/du (the integrand of eq. 13).

        From eq. 8 in homogeneous form: C' = (A' B - A B') / B^2.
        """
        u = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
        if not extrapolate and not _within_unit(u):
            return self.derivatives(u, 1)[1]          # raises the range error
        if u.size > EVAL_CHUNK:
            return np.concatenate([self.speed(u[i:i + EVAL_CHUNK], True)
                                   for i in range(0, u.size, EVAL_CHUNK)])
        h = self._homogeneous(u, 1)
        b0, b1 = h[0, :, -1:], h[1, :, -1:]
        num = h[1, :, :-1] * b0
        num -= h[0, :, :-1] * b1
        return np.sqrt(np.einsum("ij,ij->i", num, num)) / (b0[:, 0] * b0[:, 0])

    def curvature(self, u) -> np.ndarray:
        """kappa = |C' x C''| / |C'|^3 (eq. 12), for 2-D or 3-D curves."""
        u = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
        if u.size > EVAL_CHUNK:
            return np.concatenate([self.curvature(u[i:i + EVAL_CHUNK])
                                   for i in range(0, u.size, EVAL_CHUNK)])
        d = self.derivatives(u, 2)
        return curvature_from_derivatives(d[1], d[2])


def _within_unit(u: np.ndarray) -> bool:
    """Every u in [0, 1] (and none NaN: a NaN minimum or maximum fails both comparisons)."""
    return u.size == 0 or bool(u.min() >= 0.0 and u.max() <= 1.0)


def curvature_from_derivatives(d1: np.ndarray, d2: np.ndarray) -> np.ndarray:
    """Eq. 12 from first and second derivatives (N, dim)."""
    if d1.shape[1] == 2:
        cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    else:
        cross = np.linalg.norm(np.cross(d1, d2), axis=1)
    sp = np.linalg.norm(d1, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sp > 0, cross / sp ** 3, np.inf)


def _binom(n: int, k: int) -> int:
    return factorial(n) // (factorial(k) * factorial(n - k))
