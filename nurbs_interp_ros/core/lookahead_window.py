"""The look-ahead window: the junctions between the stream and the look-ahead's end, and which of
their speeds are final.

Bidirectional scanning (eqs. 22-25) lowers a junction speed only at a block too short for the
change between its two speeds: forward ``v_i+1 > v_i`` and ``L_i < min_transition_distance(v_i,
v_i+1)``, backward the mirror. A block longer than the longest change between any two speeds up
to the larger of its junction limits, ``L_i >= D*(max(c_i, c_i+1))`` with D*(c) = max over a <= b
<= c of min_transition_distance(a, b) (:func:`longest_transition`), never lowers anything, in any
pass, whatever the speeds elsewhere (speeds only decrease from their limits c). Such a
*decoupling* block splits scanning into two independent problems: the speeds before it evolve
pass by pass exactly as if the curve ended there, so they are the whole-curve speeds bit for bit
(given the same block lengths), whatever the curve does after it; and the speeds after it do not
depend on those before.

Note that nothing weaker holds in general: the reachable speed is *not* monotone in the speed one
starts from under a jerk limit with zero end accelerations (from 0 over 1 mm one reaches 27.1
mm/s at J = 20000 mm/s^3, from 1 mm/s only 26.8), so a stop at the look-ahead's end is not the
most restrictive continuation and a pessimistic/optimistic pair of scans does not bound the
whole-curve speeds.

So with decoupling blocks k < k2 in the window, junctions 0..k2 are final, blocks 0..k2 - 1 have
their final S-curves (sampled and checked, repaired where a sample breaks a limit), and blocks
0..k - 1 are committed: block k, final and checked, shields the committed junction k from the
repairs that can still come in the blocks after k2. :meth:`JunctionWindow.final` returns (k, k2).

:class:`BlockClock` keeps a block's start time as whole periods plus a fraction, so a sample's
time inside its block is exact to rounding of that fraction even after hours of motion.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from .scanning import ScanResult, scan_junction_speeds
from .scurve import ProfileLimits, min_transition_distance

__all__ = ["STREAM_CHUNK", "STREAM_FIRST_CHUNK", "BlockClock", "JunctionWindow", "braking_distance",
           "longest_transition"]

# The node's chunking of a windowed job's samples (robot.stream_job). The first chunk: the start-up
# check solves and checks it plus a path stop beyond it before any motion, so a short one starts
# the job sooner (1000 -> 600 IK solves before the first setpoint against 500-sample chunks).
# Every later one: the planning process reads the node's messages (a feed override, a hold)
# between chunks, so a chunk's IK time bounds the reaction.
STREAM_FIRST_CHUNK = 100
STREAM_CHUNK = 100

# Junctions closer than this in u are one (a corner on a curvature maximum).
SAME_U = 1e-12


def braking_distance(plim: ProfileLimits) -> float:
    """D(V): the shortest distance to stop from the feedrate with a_t, j limited."""
    return min_transition_distance(plim.v_max, 0.0, plim.a_max, plim.j_max)


# A block decouples when L >= D*(c) x (1 + this): D* is a grid maximum (relative error ~1e-7).
DECOUPLE_MARGIN = 1e-6
_GRID = 4097


def longest_transition(c: float, plim: ProfileLimits) -> float:
    """D*(c) = max over 0 <= a <= b <= c of min_transition_distance(a, b).

    The distance grows with the upper speed b, so b = c; over a it is taken on a grid plus the
    stationary points c/3 (A not reached) and A^2/(2J) (A reached).
    """
    if not c > 0.0:
        return 0.0
    A, J = plim.a_max, plim.j_max
    a = np.concatenate([np.linspace(0.0, c, _GRID), [c / 3.0, min(A * A / (2.0 * J), c)]])
    dv = c - a
    reached = dv > A * A / J
    t_j = np.where(reached, A / J, np.sqrt(dv / J))
    t_a = np.where(reached, dv / A - A / J, 0.0)
    return float(np.max((a + c) * (t_j + 0.5 * t_a)))


@dataclass(frozen=True)
class BlockClock:
    """Time n + frac periods (0 <= frac < 1)."""

    n: int
    frac: float

    def advanced(self, duration: float, period: float) -> "BlockClock":
        x = self.frac + duration / period
        q = math.floor(x)
        f = x - q
        if f >= 1.0:            # rounding at the top of the period
            q, f = q + 1, 0.0
        return BlockClock(self.n + int(q), f)

    @property
    def first_sample(self) -> int:
        """Index of the first period sample at or after this time."""
        return self.n if self.frac == 0.0 else self.n + 1

    def tau(self, k: np.ndarray, period: float) -> np.ndarray:
        """Time of samples k since this time [s]."""
        return ((k - self.n) - self.frac) * period


@dataclass
class JunctionWindow:
    """Junctions 0..m ahead of the stream (sorted by u): 0 is the last committed one with its
    final speed ``v0`` at time ``clock``; ``cap`` per block (peak-speed cap from the repair)."""

    u: list
    s: list
    limit: list
    reason: list
    v0: float
    clock: BlockClock
    cap: list = field(default_factory=list)
    end_reached: bool = False

    def __len__(self) -> int:
        return len(self.u)

    def insert(self, u: float, s: float, limit: float, reason: str) -> int:
        """Insert a junction; a block it splits keeps its cap for both halves."""
        k = bisect.bisect_left(self.u, u)
        if k == 0:
            raise ValueError(f"u = {u!r} is not after the committed junction u = {self.u[0]!r}")
        if k == len(self.u):
            self.cap.append(np.inf)                # a new block after the last junction
        else:
            self.cap.insert(k - 1, self.cap[k - 1])
        self.u.insert(k, u), self.s.insert(k, s), self.limit.insert(k, limit), self.reason.insert(k, reason)
        return k

    def nearest(self, u: float) -> int:
        """Index of the nearest uncommitted junction (>= 1), -1 if none."""
        if len(self.u) < 2:
            return -1
        arr = np.asarray(self.u[1:])
        return 1 + int(np.argmin(np.abs(arr - u)))

    def add_critical(self, u: float, s: float, speed: float) -> None:
        k = self.nearest(u)
        if k > 0 and abs(self.u[k] - u) <= SAME_U and self.reason[k] == "corner":
            self.u[k], self.s[k] = u, s           # whole-job keeps the maximum's u, limit 0
            return
        self.insert(u, s, speed, "critical point")

    def add_corner(self, u: float, s: float) -> None:
        k = self.nearest(u)
        if k > 0 and abs(self.u[k] - u) <= SAME_U:
            if self.reason[k] == "critical point":
                self.limit[k], self.reason[k] = 0.0, "corner"
            return
        self.insert(u, s, 0.0, "corner")

    def commit(self, upto: int, speed: float, clock: BlockClock) -> None:
        """Junctions before ``upto`` are behind the stream now; ``upto`` becomes the first."""
        del self.u[:upto], self.s[:upto], self.limit[:upto], self.reason[:upto], self.cap[:upto]
        self.v0, self.clock = speed, clock

    # -- speeds ---------------------------------------------------------------------------------
    def lengths(self) -> np.ndarray:
        return np.diff(np.asarray(self.s, dtype=float))

    def _capped_limits(self, plim: ProfileLimits) -> tuple[np.ndarray, np.ndarray]:
        """Junction limits lowered to the caps of the blocks on either side (as whole-job)."""
        lim = np.asarray(self.limit, dtype=float).copy()
        lim[0] = self.v0
        caps = np.minimum(np.asarray(self.cap, dtype=float), plim.v_max)
        if lim.size > 2:
            lim[1:-1] = np.minimum(lim[1:-1], np.minimum(caps[:-1], caps[1:]))
        if lim.size > 1:
            lim[-1] = min(lim[-1], caps[-1], plim.v_max)
        return lim, caps

    def speeds(self, plim: ProfileLimits) -> ScanResult:
        """Scanned speeds with the window's last junction a stop (a feasible continuation; the
        final junctions' speeds do not depend on it)."""
        lim, _ = self._capped_limits(plim)
        if not self.end_reached:
            lim[-1] = 0.0
        return scan_junction_speeds(self.lengths(), lim, plim)

    def decoupling(self, plim: ProfileLimits) -> np.ndarray:
        """Per block: True where it is a decoupling block (module docstring)."""
        lim, _ = self._capped_limits(plim)
        top = np.maximum(lim[:-1], lim[1:])
        need = np.array([self._longest(float(c), plim) for c in top])
        return self.lengths() >= need * (1.0 + DECOUPLE_MARGIN)

    def _longest(self, c: float, plim: ProfileLimits) -> float:
        cache = self.__dict__.setdefault("_longest_cache", {})
        if c not in cache:
            cache[c] = longest_transition(c, plim)
        return cache[c]

    def final(self, plim: ProfileLimits) -> tuple[int, int]:
        """(k, k2): junctions 0..k2 have their final speeds, blocks 0..k - 1 may be committed
        (k = 0: nothing yet). At the curve's end everything is final: (m, m)."""
        m = len(self.u) - 1
        if self.end_reached:
            return m, m
        idx = np.flatnonzero(self.decoupling(plim))
        if idx.size < 2:
            return 0, int(idx[-1]) if idx.size else 0
        return int(idx[-2]), int(idx[-1])

    def force_decoupling(self, plim: ProfileLimits) -> int:
        """Make a block after the last decoupling one decouple by lowering the limits of its two
        junctions to the largest c with D*(c) <= its length: the block that needs the least
        lowering (largest length / D*(its larger limit)). Slower there, but the
        look-ahead stays bounded where critical points are too dense for any block to decouple).
        Returns the block's index, -1 if no block can be used (the committed junction's speed is
        fixed, so block 0 cannot)."""
        idx = np.flatnonzero(self.decoupling(plim))
        first = max(int(idx[-1]) + 1 if idx.size else 1, 1)
        if first > len(self.u) - 2:
            return -1
        lengths = self.lengths()
        lim, _ = self._capped_limits(plim)
        top = np.maximum(lim[:-1], lim[1:])[first:]
        need = np.array([max(self._longest(float(c), plim), 1e-300) for c in top])
        k = first + int(np.argmax(lengths[first:] / need))
        target = lengths[k] / (1.0 + 4.0 * DECOUPLE_MARGIN)
        lo, hi = 0.0, plim.v_max
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if longest_transition(mid, plim) <= target else (lo, mid)
        self.limit[k], self.limit[k + 1] = min(self.limit[k], lo), min(self.limit[k + 1], lo)
        return k

    def profile_limits(self, i: int, v_start: float, v_end: float, plim: ProfileLimits) -> ProfileLimits:
        """Block i's limits: its cap lowers the peak speed (as whole-job)."""
        cap = self.cap[i]
        if cap >= plim.v_max:
            return plim
        return ProfileLimits(v_max=max(cap, v_start, v_end), a_max=plim.a_max, j_max=plim.j_max)
