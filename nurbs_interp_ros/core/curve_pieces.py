"""The curve ahead of the stream, piece by piece: arc length and critical points per piece.

A :class:`CurvePiece` is the curve between two samples of the curvature grid u_i = linspace(0, 1,
n) (``PlannerConfig.curvature_samples``, the grid whole-job planning samples): it owns the grid
samples i0 <= i < i1 for the curvature-maximum test (Sect. 3.1), an arc-length table of its own
(s measured from its start, exact at its ends) and its global start arc length. Consecutive pieces
test every interior grid sample exactly once with the same u values and neighbours, so together
they find the critical points of whole-job segmentation (the golden-section refinement runs per
piece: the refined u agree to its stopping width, ``MAXIMUM_U_TOL``).

:class:`CurveCursor` cuts the curve into pieces of about a target arc length; :class:`PieceChain`
holds the pieces still needed (from the stream's position to the look-ahead's end) and maps
u <-> global s across them.

A :class:`PieceCache` holds one job's pieces for all its planners (the first and every re-timing,
``plan_lookahead(..., pieces=)``): a re-timed plan continues on the running plan's own pieces (the
same arc-length tables, global s offsets and critical points) instead of cutting new ones at its
state, so its first chunk needs no arc-length table and no golden-section refinement.
"""
from __future__ import annotations

import bisect
import threading
from dataclasses import dataclass

import numpy as np

from .arclength import ArcLengthTable, _gauss_legendre
from .nurbs import NurbsCurve
from .segmentation import (curvature_grid, curvature_peaks, find_corners, find_curvature_maxima,
                           junction_speed_limit, refine_maxima)

__all__ = ["CurvePiece", "CurveCursor", "PieceChain", "PieceCache"]

# u(s) on a piece stops at |s(u) - s*| <= max(this x the piece's length (~45 ulp of its largest s),
# INVERSE_U_ULPS ulp of u_b x the largest parametric speed): Newton cannot resolve u finer than
# its ulp. The whole-curve table stops at 1e-15 x the whole length, which is coarser on both.
PIECE_INVERSE_REL_TOL = 1e-14
INVERSE_U_ULPS = 4.0
# Grid samples per piece: the first piece's count, and the bounds of the adaptive count.
FIRST_PIECE_GRID = 1024
MIN_PIECE_GRID = 16
MAX_PIECE_GRID = 1 << 18
# A cached piece is taken for a state only if its s(u) there is the state's s to this x the
# piece's end s (the same job's arc lengths: they agree to the inverse tolerance, ~1e-14).
CACHE_S_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class CurvePiece:
    """The curve on [u_a, u_b] = [u_{i0}, u_{i1}] of the curvature grid.

    ``critical_u``/``critical_speed``: curvature maxima found at grid samples i0 <= i < i1 whose
    v^R (eq. 21) is below the feedrate; ``corner_u``: corners with u_a <= u < u_b (u_b = 1
    included in the last piece); ``s_a``: global arc length at u_a.
    """

    index: int
    i0: int
    i1: int
    u_a: float
    u_b: float
    s_a: float
    table: ArcLengthTable
    critical_u: np.ndarray
    critical_speed: np.ndarray
    corner_u: np.ndarray

    @property
    def length(self) -> float:
        return self.table.total_length

    @property
    def s_b(self) -> float:
        return self.s_a + self.table.total_length

    @property
    def last(self) -> bool:
        return self.u_b == 1.0


class CurveCursor:
    """Cuts ``curve`` into consecutive pieces of about ``target_length`` (document units).

    The grid count of each piece is the previous piece's, scaled by target / previous length.
    With ``cache`` (a :class:`PieceCache`) a piece the cache holds at the cursor's grid index is
    taken from it (its maxima refined on demand for this threshold), and a new one is stored.
    """

    def __init__(self, curve: NurbsCurve, limits, threshold: float, n_grid: int, target_length: float,
                 cache: PieceCache | None = None):
        if int(n_grid) < 3:
            raise ValueError(f"n_grid: must be >= 3, got {n_grid!r}")
        if cache is not None and not isinstance(cache, PieceCache):
            raise ValueError(f"pieces: must be a PieceCache or None, got {type(cache).__name__}")
        self.cache = cache
        if cache is not None:
            cache.bind(curve, int(n_grid))
        self.curve, self.limits, self.threshold = curve, limits, float(threshold)
        self.n = int(n_grid)
        self.target = float(target_length)
        self.corners = find_corners(curve)
        self._i = 0
        self._count = self._first_count()
        self._s = 0.0
        self._index = 0
        self._anchor = None

    def seek(self, u: float, s: float, length: float | None = None) -> None:
        """Start at the grid interval holding ``u`` (a plan from a state of a running motion) with
        global arc length ``s`` at u: the first piece's s_a is s - its own length from u_a to u;
        ``length``: the first piece's arc length, about (from the parametric speed at u). With a
        cache holding the piece around u (the running plan's) the cursor starts on it instead."""
        if self.cache is not None:
            hit = self.cache.piece_at(u)
            if hit is not None and abs(hit.s_a + float(hit.table.s_of_u(np.array([u]))[0]) - s) <= CACHE_S_RTOL * max(
                    abs(hit.s_a) + hit.table.total_length, 1e-300):
                self._i, self._s, self._anchor = hit.i0, hit.s_a, None
                self.cache.note(s)
                return
            self.cache.clear()                    # not this plan's pieces: the new plan's from here
        i = min(max(int(np.floor(u * (self.n - 1))), 0), self.n - 2)
        while i > 0 and curvature_grid(self.n, i, i + 1)[0] > u:
            i -= 1
        while i < self.n - 2 and curvature_grid(self.n, i + 1, i + 2)[0] <= u:
            i += 1
        self._i, self._anchor = i, (float(u), float(s))
        if length is not None:
            per_sample = max(float(self.curve.speed(np.array([u]))[0]) / (self.n - 1), 1e-300)
            self._count = int(np.clip(round(length / per_sample), MIN_PIECE_GRID, MAX_PIECE_GRID))

    @property
    def done(self) -> bool:
        return self._i >= self.n - 1

    def _first_count(self) -> int:
        """Grid samples of the first piece: FIRST_PIECE_GRID, fewer where those are much longer
        than the target (a coarse grid on a long curve), so the first piece - and the work
        before the first chunk - stays about ``target`` long."""
        i1 = min(FIRST_PIECE_GRID, self.n - 1)
        u = curvature_grid(self.n, 0, i1 + 1)
        length = float(_gauss_legendre(self.curve, u[:1], u[-1:])[0])
        per_sample = max(length / i1, 1e-300)
        return int(np.clip(round(self.target / per_sample), MIN_PIECE_GRID, FIRST_PIECE_GRID))

    def next_piece(self) -> CurvePiece | None:
        if self.done:
            return None
        i0 = self._i
        stored = self.cache.get(i0) if self.cache is not None and self._anchor is None else None
        if stored is not None:
            i1, u_a, u_b, table, s_a = stored.i1, stored.u_a, stored.u_b, stored.table, stored.s_a
            cu, ck = stored.maxima(self.curve, self.threshold)
        else:
            i1 = min(i0 + max(int(self._count), 1), self.n - 1)
            u_a = float(curvature_grid(self.n, i0, i0 + 1)[0])
            u_b = float(curvature_grid(self.n, i1, i1 + 1)[0])
            table = ArcLengthTable(self.curve, interval=(u_a, u_b))
            speed = max(float(np.max(self.curve.speed(table.breaks))), table.total_length / (u_b - u_a))
            tol = max(PIECE_INVERSE_REL_TOL * table.total_length, INVERSE_U_ULPS * np.spacing(u_b) * speed)
            object.__setattr__(table, "inverse_rel_tol", tol / max(table.total_length, 1e-300))
            if self._anchor is not None:
                self._s = self._anchor[1] - float(table.s_of_u(np.array([self._anchor[0]]))[0])
                self._anchor = None
            s_a = self._s
            if self.cache is None:
                cu, ck = find_curvature_maxima(self.curve, self.n, self.threshold, index_range=(i0, i1))
            else:                                 # the same maxima, with every lower grid peak kept
                stored = _StoredPiece(i0, i1, u_a, u_b, s_a, table, *curvature_peaks(self.curve, self.n, (i0, i1)))
                cu, ck = stored.maxima(self.curve, self.threshold)
                self.cache.put(stored)
        vr = junction_speed_limit(ck, self.limits)
        crit = vr < self.limits.feedrate
        last = i1 == self.n - 1
        c = self.corners
        corner = c[(c >= u_a) & ((c < u_b) | (last & (c <= u_b)))]
        piece = CurvePiece(index=self._index, i0=i0, i1=i1, u_a=u_a, u_b=u_b, s_a=s_a, table=table,
                           critical_u=cu[crit], critical_speed=vr[crit], corner_u=corner)
        per_sample = max(table.total_length / (i1 - i0), 1e-300)
        self._count = int(np.clip(round(self.target / per_sample), MIN_PIECE_GRID, MAX_PIECE_GRID))
        self._i, self._s, self._index = i1, piece.s_b, self._index + 1
        return piece

    def note(self, s: float) -> None:
        """The stream has reached arc length s (the cache may forget pieces far behind it)."""
        if self.cache is not None:
            self.cache.note(s)


@dataclass(eq=False)
class _StoredPiece:
    """A piece as a :class:`PieceCache` holds it: grid samples i0 <= i < i1, its table and s_a, and
    every grid peak of kappa there (bracket lo, hi; grid curvature k), refined when first needed
    (max_u, max_k; NaN until then)."""

    i0: int
    i1: int
    u_a: float
    u_b: float
    s_a: float
    table: ArcLengthTable
    lo: np.ndarray
    hi: np.ndarray
    k: np.ndarray
    max_u: np.ndarray = None
    max_k: np.ndarray = None

    def __post_init__(self):
        self.max_u, self.max_k = np.full(self.k.size, np.nan), np.full(self.k.size, np.nan)

    @property
    def s_b(self) -> float:
        return self.s_a + self.table.total_length

    def maxima(self, curve: NurbsCurve, threshold: float):
        """(u, kappa) of the refined maxima whose grid peak is above ``threshold``: those missing
        are refined together (for the first threshold asked: find_curvature_maxima's, bit for bit)."""
        need = self.k > threshold
        todo = need & np.isnan(self.max_u)
        if np.any(todo):
            u, k = refine_maxima(curve, self.lo[todo], self.hi[todo])
            mu, mk = self.max_u.copy(), self.max_k.copy()
            mu[todo], mk[todo] = u, k
            self.max_u, self.max_k = mu, mk
        if not np.any(need):
            return np.zeros(0), np.zeros(0)
        return self.max_u[need], self.max_k[need]


class PieceCache:
    """One job's curve pieces, shared by its planners: the first fills it, a re-timed one starts on
    the piece around its state and reads on (``plan_lookahead(..., pieces=)``); the pieces form one
    chain (a new piece is kept only where the chain ends). Pieces ending more than ``keep_length``
    (document units) before the furthest stream position noted are dropped, so it holds about
    keep_length plus the look-ahead. Thread-safe (a planning thread and a re-timing's)."""

    def __init__(self, keep_length: float):
        x = keep_length
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not np.isfinite(x) or x <= 0:
            raise ValueError(f"keep_length: must be a finite number > 0, got {x!r}")
        self.keep_length = float(x)
        self._lock = threading.Lock()
        self._pieces: list[_StoredPiece] = []
        self._curve_key = self._doc = self._curve = None
        self._position = -np.inf

    def curve_of(self, doc, build) -> NurbsCurve:
        """The curve of ``doc`` (``build(doc)``), built once for the document the cache last saw."""
        with self._lock:
            if self._doc is doc:
                return self._curve
        curve = build(doc)
        with self._lock:
            self._doc, self._curve = doc, curve
        return curve

    def bind(self, curve: NurbsCurve, n_grid: int) -> None:
        """ValueError unless every planner of the cache has the same curve and curvature grid."""
        key = (curve.degree, curve.control_points.tobytes(), curve.weights.tobytes(), curve.knots.tobytes(), n_grid)
        with self._lock:
            if self._curve_key is None:
                self._curve_key = key
            elif key != self._curve_key:
                raise ValueError("pieces: the cache holds another curve's (or curvature grid's) pieces")

    def __len__(self) -> int:
        return len(self._pieces)

    @property
    def span(self) -> tuple:
        """(s at the first piece's start, s at the last piece's end); (nan, nan) when empty."""
        with self._lock:
            p = self._pieces
            return (p[0].s_a, p[-1].s_b) if p else (float("nan"), float("nan"))

    def piece_at(self, u: float) -> _StoredPiece | None:
        """The piece with u_a <= u < u_b (u_b = u = 1 for the last), None if not held."""
        with self._lock:
            p = self._pieces
            k = bisect.bisect_right([x.u_a for x in p], u) - 1
            if k < 0 or not (u < p[k].u_b or (u == p[k].u_b == 1.0)):
                return None
            return p[k]

    def get(self, i0: int) -> _StoredPiece | None:
        with self._lock:
            p = self._pieces
            k = bisect.bisect_left([x.i0 for x in p], i0)
            return p[k] if k < len(p) and p[k].i0 == i0 else None

    def put(self, piece: _StoredPiece) -> None:
        with self._lock:
            if not self._pieces or piece.i0 == self._pieces[-1].i1:
                self._pieces.append(piece)

    def clear(self) -> None:
        with self._lock:
            self._pieces.clear()

    def note(self, s: float) -> None:
        with self._lock:
            self._position = max(self._position, float(s))
            p, edge = self._pieces, self._position - self.keep_length
            k = 0
            while k < len(p) - 1 and p[k].s_b < edge:
                k += 1
            del p[:k]


class PieceChain:
    """The pieces from the stream's position to the look-ahead's end, in order."""

    def __init__(self):
        self.pieces: list[CurvePiece] = []
        self._u_a: list[float] = []
        self._s_a: list[float] = []

    def append(self, piece: CurvePiece) -> None:
        self.pieces.append(piece)
        self._u_a.append(piece.u_a)
        self._s_a.append(piece.s_a)

    def drop_before_u(self, u: float) -> None:
        """Forget the pieces that end before u (behind the stream)."""
        k = 0
        while k < len(self.pieces) - 1 and self.pieces[k].u_b < u:
            k += 1
        if k:
            del self.pieces[:k], self._u_a[:k], self._s_a[:k]

    @property
    def u_end(self) -> float:
        return self.pieces[-1].u_b

    @property
    def s_end(self) -> float:
        return self.pieces[-1].s_b

    def _by_u(self, u: float) -> int:
        return min(max(bisect.bisect_right(self._u_a, u) - 1, 0), len(self.pieces) - 1)

    def s_of_u(self, u) -> np.ndarray:
        """Global arc length at u (u within the chain)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        out = np.empty(u.size)
        idx = np.clip(np.searchsorted(self._u_a, u, side="right") - 1, 0, len(self.pieces) - 1)
        for k in np.unique(idx):
            m = idx == k
            p = self.pieces[k]
            out[m] = p.s_a + p.table.s_of_u(u[m])
        return out

    def u_of_s(self, s, approx: bool = False) -> np.ndarray:
        """u at global arc length s; the chain's end s gives exactly its end u. ``approx``: the
        tables' Hermite interpolation only (ArcLengthTable.u_of_s_approx, ~1e-6 in u)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        out = np.empty(s.size)
        idx = np.clip(np.searchsorted(self._s_a, s, side="right") - 1, 0, len(self.pieces) - 1)
        for k in np.unique(idx):
            m = idx == k
            p = self.pieces[k]
            out[m] = (p.table.u_of_s_approx if approx else p.table.u_of_s)(s[m] - p.s_a)
        return out

    def length_between(self, ua: np.ndarray, ub: np.ndarray) -> np.ndarray:
        """Arc length from ua to ub (ua <= ub, elementwise), piece by piece (no large-s cancellation)."""
        ua, ub = np.atleast_1d(ua).astype(float), np.atleast_1d(ub).astype(float)
        ia = np.clip(np.searchsorted(self._u_a, ua, side="right") - 1, 0, len(self.pieces) - 1)
        ib = np.clip(np.searchsorted(self._u_a, ub, side="right") - 1, 0, len(self.pieces) - 1)
        # ub on a piece's start belongs to the piece before (no empty integral over the next one)
        ib = np.where((ib > ia) & (ub == np.asarray(self._u_a)[ib]), ib - 1, ib)
        out = np.empty(ua.size)
        same = ia == ib
        for k in np.unique(ia[same]):
            m = same & (ia == k)
            out[m] = self.pieces[k].table.length_between(ua[m], ub[m])
        for n in np.flatnonzero(~same):
            total = 0.0
            for k in range(ia[n], ib[n] + 1):
                p = self.pieces[k]
                a, b = max(ua[n], p.u_a), min(ub[n], p.u_b)
                total += float(p.table.length_between(a, b)[0])
            out[n] = total
        return out
