"""Arc length of a NURBS curve (paper eqs. 13-16).

Two methods:

* :func:`adaptive_simpson` - the paper's Simpson rule (eq. 14) with adaptive bisection
  (eqs. 15-16), vectorised level by level; used by ``method="paper"``.
* :class:`ArcLengthTable` - Gauss-Legendre quadrature on an adaptively refined partition of the
  knot spans, giving s(u) and its inverse u(s) to ~1e-13 relative; used by ``method="corrected"``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .nurbs import NurbsCurve

__all__ = ["ArcLengthTable", "adaptive_simpson", "simpson", "u_of_s_near"]

GL_ORDER = 16
_GL_RULE = np.polynomial.legendre.leggauss(GL_ORDER)
# Newton steps of u(s) are short (the Hermite start is within ~1e-6 of the root in u): a few
# points integrate |C'| over them to machine precision.
STEP_GL_ORDER = 6
_STEP_RULE = np.polynomial.legendre.leggauss(STEP_GL_ORDER)
# length_between uses the STEP_GL_ORDER rule on steps shorter than this fraction of their interval.
SHORT_STEP_FRACTION = 0.25
# A table interval is split until one GL_ORDER rule and two half rules agree to this (relative).
TABLE_REL_TOL = 1e-15
MAX_TABLE_LEVELS = 30
# Newton on s(u) = s* stops when |s(u) - s*| <= INVERSE_ABS_TOL_FACTOR * total length.
INVERSE_ABS_TOL_FACTOR = 1e-15
INVERSE_MAX_ITER = 30


def _gauss_legendre(curve: NurbsCurve, a: np.ndarray, b: np.ndarray, rule=_GL_RULE) -> np.ndarray:
    """Integral of |C'(u)| from a_i to b_i (either order) for arrays a, b with a Gauss-Legendre
    ``rule`` (nodes, weights): GL_ORDER points, or ``_STEP_RULE`` for short Newton steps."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    x, w = rule
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[:, None] + half[:, None] * x[None, :]
    speed = curve.speed(nodes.ravel(), extrapolate=True).reshape(nodes.shape)
    return half * (speed @ w)


@dataclass(frozen=True, eq=False)
class ArcLengthTable:
    """Accurate s(u) and u(s): cumulative Gauss-Legendre lengths on a refined partition.

    ``breaks`` are the knot span boundaries, bisected until each interval's GL rule agrees with
    its two halves to ``TABLE_REL_TOL`` of the total length; ``cumulative[i]`` = s(breaks[i]).
    ``interval`` (u_a, u_b) restricts the table to that piece of the curve: s is then measured
    from u_a and u_of_s returns exactly u_a / u_b at its ends (the whole curve: 0 and 1).
    ``inverse_rel_tol``: u_of_s stops when |s(u) - s*| <= this x the table's length.
    """

    curve: NurbsCurve
    interval: tuple = (0.0, 1.0)
    inverse_rel_tol: float = INVERSE_ABS_TOL_FACTOR
    breaks: np.ndarray = field(init=False)
    cumulative: np.ndarray = field(init=False)

    def __post_init__(self):
        edges = self.curve.span_breaks
        u_a, u_b = (float(x) for x in self.interval)
        if (u_a, u_b) != (0.0, 1.0):
            if not 0.0 <= u_a < u_b <= 1.0:
                raise ValueError(f"interval: must satisfy 0 <= u_a < u_b <= 1, got {self.interval!r}")
            edges = np.concatenate([[u_a], edges[(edges > u_a) & (edges < u_b)], [u_b]])
        a, b = edges[:-1], edges[1:]
        whole = _gauss_legendre(self.curve, a, b)
        total_estimate = float(np.sum(whole))
        done_a, done_len = [], []
        for _ in range(MAX_TABLE_LEVELS):
            m = 0.5 * (a + b)
            left = _gauss_legendre(self.curve, a, m)
            right = _gauss_legendre(self.curve, m, b)
            ok = np.abs(left + right - whole) <= TABLE_REL_TOL * total_estimate + 1e-300
            done_a.append(np.concatenate([a[ok], m[ok]]))
            done_len.append(np.concatenate([left[ok], right[ok]]))
            if np.all(ok):
                break
            bad = ~ok
            a = np.concatenate([a[bad], m[bad]])
            b = np.concatenate([m[bad], b[bad]])
            whole = np.concatenate([left[bad], right[bad]])
        else:
            # Accept what remains (intervals at machine-precision width); keep them too.
            done_a.append(a)
            done_len.append(whole)
        starts = np.concatenate(done_a)
        lengths = np.concatenate(done_len)
        order = np.argsort(starts)
        starts, lengths = starts[order], lengths[order]
        breaks = np.append(starts, edges[-1])
        cumulative = np.concatenate([[0.0], np.cumsum(lengths)])
        for name, arr in (("breaks", breaks), ("cumulative", cumulative)):
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def total_length(self) -> float:
        return float(self.cumulative[-1])

    def _interval(self, u: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.breaks, u, side="right") - 1, 0, len(self.breaks) - 2)

    def s_of_u(self, u) -> np.ndarray:
        """Arc length from u = 0 to u (eq. 13), vectorised."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        i = self._interval(u)
        return self.cumulative[i] + _gauss_legendre(self.curve, self.breaks[i], u)

    def length_between(self, ua, ub) -> np.ndarray:
        """Arc length from ua to ub (elementwise, ua <= ub), without cancellation of large s."""
        ua = np.atleast_1d(np.asarray(ua, dtype=float))
        ub = np.atleast_1d(np.asarray(ub, dtype=float))
        ia, ib = self._interval(ua), self._interval(ub)
        same = ia == ib
        out = np.empty_like(ua)
        # A step much shorter than its table interval needs few points: there both rules agree
        # to the ~1e-14 relative floor set by rounding the nodes' positions in u.
        width = self.breaks[ia + 1] - self.breaks[ia]
        short = same & ((ub - ua) <= SHORT_STEP_FRACTION * width)
        long_ = same & ~short
        out[short] = _gauss_legendre(self.curve, ua[short], ub[short], _STEP_RULE)
        out[long_] = _gauss_legendre(self.curve, ua[long_], ub[long_])
        d = ~same
        if np.any(d):
            head = _gauss_legendre(self.curve, ua[d], self.breaks[ia[d] + 1])
            tail = _gauss_legendre(self.curve, self.breaks[ib[d]], ub[d])
            out[d] = head + (self.cumulative[ib[d]] - self.cumulative[ia[d] + 1]) + tail
        return out

    def _hermite_guess(self, s, j, lo, hi, s_lo, width):
        """Cubic Hermite interpolation of u(s) in table interval j, slopes du/ds = 1/|C'|."""
        if not hasattr(self, "_break_speed"):
            object.__setattr__(self, "_break_speed", self.curve.speed(self.breaks, extrapolate=True))
        sp = self._break_speed
        du = hi - lo
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(width > 0, (s - s_lo) / width, 0.0)
            m0 = np.where(sp[j] > 0, width / (sp[j] * du), 1.0)        # slopes in unit interval
            m1 = np.where(sp[j + 1] > 0, width / (sp[j + 1] * du), 1.0)
        ok = np.isfinite(m0) & np.isfinite(m1) & (du > 0)
        m0, m1 = np.where(ok, m0, 1.0), np.where(ok, m1, 1.0)
        h = x * x * (3 - 2 * x) + m0 * x * (1 - x) ** 2 - m1 * x * x * (1 - x)
        return lo + np.clip(h, 0.0, 1.0) * du

    def u_of_s_approx(self, s) -> np.ndarray:
        """u(s) by the cubic Hermite interpolation of the table alone (no Newton: within ~1e-6 of
        :meth:`u_of_s` in u), for grids that only look up the curve's shape near s."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.total_length)
        j = np.clip(np.searchsorted(self.cumulative, s, side="right") - 1, 0, len(self.breaks) - 2)
        s_lo = self.cumulative[j]
        lo, hi = self.breaks[j], self.breaks[j + 1]
        return np.clip(self._hermite_guess(s, j, lo, hi, s_lo, self.cumulative[j + 1] - s_lo), lo, hi)

    def u_of_s(self, s, u_guess=None) -> np.ndarray:
        """Inverse of :meth:`s_of_u`: safeguarded Newton on s(u) - s* = 0 in the table interval.

        s is clipped to [0, total_length]; s = total_length returns exactly the table's last
        break (1.0 for the whole curve) and s = 0 exactly its first (0.0).
        """
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.total_length)
        j = np.clip(np.searchsorted(self.cumulative, s, side="right") - 1, 0, len(self.breaks) - 2)
        lo, hi = self.breaks[j].copy(), self.breaks[j + 1].copy()
        s_lo = self.cumulative[j]
        width = self.cumulative[j + 1] - s_lo
        if u_guess is None:
            u = self._hermite_guess(s, j, lo, hi, s_lo, width)
        else:
            u = np.clip(np.asarray(u_guess, dtype=float), lo, hi)
        tol = self.inverse_rel_tol * max(self.total_length, 1e-300)
        # Residual f(u) = s(u) - s*: the first from the interval start (GL_ORDER points), later
        # ones by adding the short integral from the previous iterate (STEP_GL_ORDER points).
        f_all = s_lo + _gauss_legendre(self.curve, self.breaks[j], u) - s
        active = np.ones(s.shape, dtype=bool)
        for _ in range(INVERSE_MAX_ITER):
            ia = np.flatnonzero(active)
            ua, f = u[ia], f_all[ia]
            lo[ia] = np.where(f < 0, ua, lo[ia])
            hi[ia] = np.where(f > 0, ua, hi[ia])
            done = np.abs(f) <= tol
            active[ia[done]] = False
            if not np.any(active):
                break
            ia, ua, f = ia[~done], ua[~done], f[~done]
            ds = self.curve.speed(ua, extrapolate=True)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = ua - f / ds
            bad = ~np.isfinite(step) | (step <= lo[ia]) | (step >= hi[ia])
            new_u = np.where(bad, 0.5 * (lo[ia] + hi[ia]), step)
            u[ia] = new_u
            f_all[ia] = f + _gauss_legendre(self.curve, ua, new_u, _STEP_RULE)
        u = np.where(s >= self.total_length, self.breaks[-1], u)
        return np.where(s <= 0.0, self.breaks[0], u)


def u_of_s_near(curve: NurbsCurve, u_a, s_a, s, abs_tol: float, guess=None) -> np.ndarray:
    """u where the arc length is s, from a nearby known point (u_a, s_a = s(u_a)) at or before
    each s (elementwise, e.g. the samples of a motion just planned): Newton on
    s_a + integral of |C'| from u_a to u = s, the first residual by the GL_ORDER rule over
    [u_a, first guess], each step's by the STEP_GL_ORDER one, until |residual| <= abs_tol; u
    stays within [0, 1]. No table: for points within a short distance of their u_a. ``guess``:
    the first u (default: a step along the tangent at u_a)."""
    u_a, s_a, s = (np.atleast_1d(np.asarray(x, dtype=float)) for x in (u_a, s_a, s))
    u = np.clip(u_a + (s - s_a) / curve.speed(u_a, extrapolate=True) if guess is None
                else np.asarray(guess, dtype=float), 0.0, 1.0)
    f = s_a + _gauss_legendre(curve, u_a, u) - s
    for _ in range(INVERSE_MAX_ITER):
        if np.all(np.abs(f) <= abs_tol):
            break
        new = np.clip(u - f / curve.speed(u, extrapolate=True), 0.0, 1.0)
        f = f + _gauss_legendre(curve, u, new, _STEP_RULE)
        u = new
    return u


def simpson(curve: NurbsCurve, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Eq. 14: S(a, b) = (b - a)/6 [s'(a) + 4 s'((a+b)/2) + s'(b)], s' = |C'|."""
    m = 0.5 * (a + b)
    sp = curve.speed(np.concatenate([a, m, b]), extrapolate=True).reshape(3, -1)
    return (b - a) / 6.0 * (sp[0] + 4.0 * sp[1] + sp[2])


def adaptive_simpson(curve: NurbsCurve, u_a, u_b, tol: float, max_depth: int = 40) -> np.ndarray:
    """The paper's iterated Simpson arc length fs(u_a, u_b) (eqs. 15-16), elementwise.

    An interval is split at its midpoint; it is accepted when
    |S(a, m) + S(m, b) - S(a, b)| / 10 < tol, contributing S(a, m) + S(m, b); otherwise both
    halves are refined with the same tolerance. Evaluated level by level (vectorised).
    """
    u_a = np.atleast_1d(np.asarray(u_a, dtype=float))
    u_b = np.atleast_1d(np.asarray(u_b, dtype=float))
    result = np.zeros(u_a.shape)
    owner = np.arange(u_a.size)
    a, b = u_a.copy(), u_b.copy()
    whole = simpson(curve, a, b)
    for depth in range(max_depth):
        m = 0.5 * (a + b)
        left, right = simpson(curve, a, m), simpson(curve, m, b)
        ok = np.abs(left + right - whole) / 10.0 < tol
        if depth == max_depth - 1:
            ok[:] = True
        np.add.at(result, owner[ok], left[ok] + right[ok])
        bad = ~ok
        if not np.any(bad):
            break
        owner = np.concatenate([owner[bad], owner[bad]])
        a, b = np.concatenate([a[bad], m[bad]]), np.concatenate([m[bad], b[bad]])
        whole = np.concatenate([left[bad], right[bad]])
    return result
