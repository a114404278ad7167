"""Windowed planning: the motion planned ahead of the stream over a bounded look-ahead window and
produced as fixed-size chunks of period samples, so the time to the first sample and the memory
are bounded by the window, not by the job.

The pipeline is whole-job planning's (``plan.py``, corrected method), run piece by piece:

1. The curve is cut into pieces of about max(4 D(V), 1 s x V) of arc length (D(V) the
   braking distance from the feedrate); each piece gets its own arc-length table and the
   critical points of its share of the whole-job curvature grid (``curve_pieces``).
2. The look-ahead is extended piece by piece. A block longer than the longest speed change its
   junction limits allow never triggers velocity scanning, so it splits scanning in two
   (``lookahead_window``): with two such *decoupling* blocks k < k2 in the look-ahead, the
   speeds of junctions 0..k2 are the whole-job speeds bit for bit (for the same block lengths),
   whatever lies beyond. Blocks 0..k2 - 1 get their S-curves and are sampled at t_k = k T_s,
   every sample is checked as in whole-job planning (v <= v^R(kappa(u_k)), chord error) and
   repaired (junction added or lowered, block capped) until none breaks a limit; blocks 0..k - 1
   are committed: their samples are final and streamed. At the curve's end everything is final.
3. Where critical points are so dense that no block decouples over ``max_lookahead_time`` x V of
   look-ahead, the longest block after the last decoupling one is made to decouple by lowering
   its two junction limits (``stats.forced_decouplings``; the only departure from whole-job
   speeds, slower there, to keep the look-ahead bounded).
4. A junction-free stretch longer than max(4.000001 D(V), ``max_block_time`` x V) is split by a
   junction at the feedrate at least 2 D(V) from either end (reason ``"split"``): the motion cruises
   at V there in the whole-job plan, so the split changes nothing but bounds the look-ahead.

The samples are the S-curve schedule at t_k = k T_s without a time stretch; the last sample is the
first period at or after the end of the motion, exactly the end state (u = 1, v = a = j = 0): the
motion reaches the end within the last period and stands there. Whole-job planning stretches
its schedule to end on the period instead, so with the same junction speeds both have the same
number of samples; between the samples they differ by that stretch (< one period over the job).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from .curve_pieces import CurveCursor, PieceCache, PieceChain
from .lookahead_window import SAME_U, BlockClock, JunctionWindow, braking_distance
from .path_state import PathState, capped_limits
from .interpolation import profile_limits
from .plan import Block, Junction, PlannerConfig, PlanningError, Samples, _mm_to_units, curve_from_document
from .repair import REPAIR_ABS_FLOOR, REPAIR_DETECT_TOLERANCE, JunctionList, allowed_speed, repair_junctions
from .scurve import InfeasibleProfile, plan_profile
from .segmentation import curvature_grid
from .verify import FLUCTUATION_MIN_FEED_FRACTION, LimitFigures, centripetal_acceleration

__all__ = ["LookaheadConfig", "SampleChunk", "LookaheadStats", "LookaheadPlanner", "plan_lookahead", "collect"]


@dataclass(frozen=True)
class LookaheadConfig:
    """chunk_samples: samples per chunk yielded (the first: first_chunk_samples, if given - a
    small first chunk is checked and handed on sooner); piece_braking_distances / piece_time: a curve
    piece is about max(this many D(V), this many seconds at V) long; max_block_time: junction-free
    stretches longer than this many seconds at V are split; max_lookahead_time: the look-ahead
    (seconds at V) beyond which a decoupling block is forced; keep_records: keep every committed
    junction and block (small: a few per second of motion) for reports and tests."""

    chunk_samples: int = 500
    first_chunk_samples: int | None = None
    piece_braking_distances: float = 4.0
    piece_time: float = 1.0
    max_block_time: float = 2.0
    max_lookahead_time: float = 4.0
    keep_records: bool = True

    def __post_init__(self):
        if int(self.chunk_samples) < 1:
            raise ValueError(f"chunk_samples: must be >= 1, got {self.chunk_samples!r}")
        if self.first_chunk_samples is not None and int(self.first_chunk_samples) < 1:
            raise ValueError(f"first_chunk_samples: must be >= 1, got {self.first_chunk_samples!r}")
        for name in ("piece_braking_distances", "piece_time", "max_block_time", "max_lookahead_time"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")


@dataclass(frozen=True)
class SampleChunk:
    """Samples k0 .. k0 + len - 1: t [s], u, points (N, 3), s, v, a, j (document units)."""

    k0: int
    t: np.ndarray
    u: np.ndarray
    points: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    last: bool

    def __len__(self) -> int:
        return int(self.t.size)


@dataclass
class LookaheadStats:
    """Window figures: the look-ahead's largest extent beyond the stream's junction (arc length,
    junctions, samples checked at once, curve pieces held) and the work done."""

    pieces: int = 0
    steps: int = 0
    commits: int = 0
    repairs: int = 0
    splits: int = 0
    forced_decouplings: int = 0
    max_lookahead_length: float = 0.0
    max_window_junctions: int = 0
    max_window_samples: int = 0
    max_pieces_held: int = 0
    braking_distance: float = 0.0
    first_chunk_s: float = float("nan")
    plan_time_s: float = 0.0
    transition_attempts: int = 0
    transition_end: tuple = ()          # a re-timing's transition: its junction's u, its end speed, duration


class _Figures:
    """Running maxima of the limit figures over the committed samples."""

    def __init__(self):
        self.v = self.a = self.j = self.ac = self.ce = self.fl = 0.0
        self.fl_sq, self.fl_n = 0.0, 0

    def add(self, v, a, j, ac, ce, fl):
        self.v, self.a = max(self.v, float(np.max(v))), max(self.a, float(np.max(np.abs(a))))
        self.j, self.ac = max(self.j, float(np.max(np.abs(j)))), max(self.ac, float(np.max(ac)))
        if ce.size:
            self.ce = max(self.ce, float(np.max(ce)))
        if fl.size:
            self.fl = max(self.fl, float(np.max(fl)))
            self.fl_sq, self.fl_n = self.fl_sq + float(np.sum(fl * fl)), self.fl_n + int(fl.size)

    def figures(self, limits) -> LimitFigures:
        lim = {k: getattr(limits, k) for k in ("feedrate", "max_tangential_acceleration", "max_jerk",
                                               "max_centripetal_acceleration", "chord_error", "period")}
        rms = float(np.sqrt(self.fl_sq / self.fl_n)) if self.fl_n else 0.0
        return LimitFigures(max_feedrate=self.v, max_tangential_acceleration=self.a, max_jerk=self.j,
                            max_centripetal_acceleration=self.ac, max_chord_error=self.ce,
                            feed_fluctuation_max=self.fl, feed_fluctuation_rms=rms, limits=lim)


@dataclass
class _Sampled:
    """Samples of blocks 0..f-1 of the window (after the previous committed sample, if any)."""

    k: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    per_block: list
    clocks: list
    profiles: list
    end: bool
    u: np.ndarray = None
    points: np.ndarray = None
    check: tuple = field(default=None, repr=False)


class LookaheadPlanner:
    """Iterate over it for the motion's :class:`SampleChunk` s; afterwards ``junctions``, ``blocks``,
    ``figures``, ``duration``, ``u_end``, ``end_speed``, ``end_state``, ``held`` and ``stats``
    describe the motion.

    With ``start`` (a :class:`~.path_state.PathState` of a running motion) the motion continues from
    it (``retime``: hold, resume or re-timing); ``feed_scale`` x the document's feedrate is the feed
    cap (``limits.feedrate`` is that cap; every other limit is the document's); 0 is a hold.
    ``pieces``: the job's :class:`~.curve_pieces.PieceCache` (shared with its other plans), or None.
    """

    def __init__(self, doc, config: PlannerConfig | None = None, lookahead: LookaheadConfig | None = None, *,
                 start: PathState | None = None, feed_scale: float = 1.0, pieces=None):
        self.feed_scale, self.limits = capped_limits(doc.limits, feed_scale, start)
        self.cfg = config or PlannerConfig()
        if self.cfg.method != "corrected":
            raise ValueError(f"method: the look-ahead planner implements 'corrected', got {self.cfg.method!r}")
        self.la = lookahead or LookaheadConfig()
        self.start, self.held, self.end_state, self.doc = start, False, None, doc
        self.curve = pieces.curve_of(doc, curve_from_document) if isinstance(pieces, PieceCache) else curve_from_document(doc)
        self.plim = profile_limits(self.limits)
        self.period = self.limits.period
        d = braking_distance(self.plim)
        v = self.limits.feedrate
        self.stats = LookaheadStats(braking_distance=d)
        self.split_length = max(4.000001 * d, self.la.max_block_time * v)
        # a maximum is critical where v^R < the cap: above the feedrate, the threshold scales as v^R^-2
        threshold = self.cfg.curvature_threshold_per_mm / _mm_to_units(doc) / max(self.feed_scale, 1.0) ** 2
        self.cursor = CurveCursor(self.curve, self.limits, threshold, self.cfg.curvature_samples,
                                  max(self.la.piece_braking_distances * d, self.la.piece_time * v), pieces)
        self.chain = PieceChain()
        u0, s0 = (0.0, 0.0) if start is None else (start.u, start.s)
        self._u_floor = -np.inf if start is None else u0 + SAME_U
        self._k_first = 0 if start is None else start.k + 1
        self.window = JunctionWindow(u=[u0], s=[s0], limit=[0.0], reason=["start"], v0=0.0,
                                     clock=BlockClock(0, 0.0))
        self.junctions: list[Junction] = [Junction(u=0.0, s=0.0, speed_limit=0.0, speed=0.0, reason="start")]
        self.blocks: list[Block] = []
        self._fig = _Figures()
        self._prev = None                       # the last committed sample (k, s, v, a, j, u, point)
        self._out, self._cache = [], {}          # samples committed, not yet out; block samples by key
        self._out_n, self.finished = 0, False
        self.figures: LimitFigures | None = None
        self.duration = self.u_end = self.end_speed = None

    # -- the look-ahead ---------------------------------------------------------------------------
    def _extend(self) -> None:
        piece = self.cursor.next_piece()
        chain, w = self.chain, self.window
        chain.append(piece)
        self.stats.pieces += 1
        for u, vr in zip(piece.critical_u, piece.critical_speed):
            if u > self._u_floor:
                w.add_critical(float(u), float(chain.s_of_u(u)[0]), float(vr))
        for u in piece.corner_u:
            if u > self._u_floor:
                w.add_corner(float(u), float(chain.s_of_u(u)[0]))
        if piece.last:
            w.insert(1.0, piece.s_b, 0.0, "end")
            w.end_reached = True
            return
        # no junction can come before the grid sample i1 - 1 any more (a maximum there refines >= it)
        settled = float(chain.s_of_u(curvature_grid(self.cfg.curvature_samples, piece.i1 - 1, piece.i1))[0])
        while settled - w.s[-1] > self.split_length:
            u = float(chain.u_of_s(w.s[-1] + 0.5 * self.split_length)[0])
            w.insert(u, float(chain.s_of_u(u)[0]), self.limits.feedrate, "split")
            self.stats.splits += 1

    # -- sampling and checking ----------------------------------------------------------------------
    def _block_samples(self, i: int, v_start: float, v_end: float, clock: BlockClock):
        """Block i's S-curve and its samples (cached: a block is sampled again only if changed);
        u is filled in by :meth:`_sample`, for all new blocks in one u(s) evaluation."""
        w = self.window
        key = (w.u[i], w.u[i + 1], v_start, v_end, w.cap[i], clock.n, clock.frac)
        hit = self._cache.get(key)
        if hit is None:
            prof = plan_profile(w.s[i + 1] - w.s[i], v_start, v_end, w.profile_limits(i, v_start, v_end, self.plim))
            nxt = clock.advanced(prof.duration, self.period)
            k = np.arange(max(clock.first_sample, self._k_first), nxt.first_sample)
            st = prof.evaluate(np.clip(clock.tau(k, self.period), 0.0, prof.duration))
            hit = self._cache[key] = [prof, nxt, k, w.s[i] + st.s, st.v, st.a, st.j, None]
        return hit

    def _sample(self, speeds: np.ndarray, f: int, end: bool) -> _Sampled:
        w = self.window
        parts, per_block, clocks, profiles = [], [], [w.clock], []
        for i in range(f):
            hit = self._block_samples(i, float(speeds[i]), float(speeds[i + 1]), clocks[-1])
            parts.append(hit)
            per_block.append(hit[2].size), clocks.append(hit[1]), profiles.append(hit[0])
        new = [h for h in parts if h[7] is None]
        if new:                      # u(s) of every newly sampled block at once
            u_new = self.chain.u_of_s(np.concatenate([h[3] for h in new]))
            for h, u in zip(new, np.split(u_new, np.cumsum([h[3].size for h in new])[:-1])):
                h[7] = u
        parts = [h[2:] for h in parts]
        if end:       # the end state at the first period at or after the end of the motion
            z = np.zeros(1)
            parts.append((np.array([clocks[-1].first_sample]), np.array([w.s[-1]]), z, z, z, np.ones(1)))
        k, s, v, a, j, u = (np.concatenate([p[n] for p in parts]) for n in range(6))
        return _Sampled(k=k, s=s, v=v, a=a, j=j, per_block=per_block, clocks=clocks, profiles=profiles,
                        end=end, u=u)

    def _check(self, smp: _Sampled):
        """Per-sample check of whole-job planning, with the previous committed sample in front."""
        if self._prev is not None:
            pk, ps, pv, pa, pj, pu, _ = self._prev
            u = np.concatenate([[pu], smp.u])
            s, v = np.concatenate([[ps], smp.s]), np.concatenate([[pv], smp.v])
        else:
            u, s, v = smp.u, smp.s, smp.v
        pts = self.curve(u)
        check = allowed_speed(self.curve, u, v, self.limits, pts)
        allowed, binding, kappa, chord = check.allowed, check.binding, check.kappa, check.chord
        too_fast = v > allowed * (1.0 + REPAIR_DETECT_TOLERANCE) + REPAIR_ABS_FLOOR * self.limits.feedrate
        if self._prev is not None:
            too_fast[0] = False                 # committed: checked already
        smp.points = pts
        smp.check = (u, s, v, allowed, binding, kappa, chord, too_fast)
        return smp.check

    def _repair(self, smp: _Sampled) -> bool:
        u, s, v, allowed, binding, kappa, chord, too_fast = smp.check
        w = self.window
        jn = JunctionList(list(w.u), list(w.limit), ["start", *w.reason[1:]], list(w.cap))
        changed = repair_junctions(jn, self.cfg.repair_speed_factor, np.asarray(w.s), SimpleNamespace(s=s, v=v), u, allowed, binding,
                                   too_fast, self.period)
        if changed:
            known = dict(zip(w.u, w.s))
            w.s = [known[x] if x in known else float(self.chain.s_of_u(x)[0]) for x in jn.u]
            w.u, w.limit, w.cap = jn.u, jn.limit, jn.cap
            w.reason = [w.reason[0], *jn.reason[1:]]
        return changed

    # -- one step: scan, check, commit ----------------------------------------------------------------
    def _step(self) -> bool:
        """Commit what the look-ahead makes final; False if it needs extending first."""
        w, cfg = self.window, self.cfg
        if len(w) < 2:
            return False
        self.stats.steps += 1
        for repairs in range(cfg.max_repair_iterations + 1):
            k, f = w.final(self.plim)          # commit blocks 0..k-1; junctions 0..f are final
            if k <= 0:
                return False
            try:
                x = w.speeds(self.plim)
            except InfeasibleProfile as exc:
                # only a repair cascade reaching back to the committed junction does this: its
                # committed speed cannot meet a limit added since (the samples so far hold the limits)
                raise PlanningError(f"look-ahead: the committed speed {w.v0:.6g} at u = {w.u[0]:.9f} "
                                    f"cannot meet a junction limit added after it: {exc}") from exc
            smp = self._sample(x.speeds, f, w.end_reached and f == len(w) - 1)
            too_fast = self._check(smp)[-1]
            self.stats.max_window_samples = max(self.stats.max_window_samples, int(smp.k.size))
            if not np.any(too_fast):
                break
            if repairs == cfg.max_repair_iterations or not self._repair(smp):
                u, s, v, allowed, binding = smp.check[:5]
                worst = int(np.argmax(v - allowed * (1.0 + REPAIR_DETECT_TOLERANCE)))
                raise PlanningError(
                    f"limits still broken after {repairs} junction repairs: u = {u[worst]:.9f} has "
                    f"v = {v[worst]:.6g} > allowed {allowed[worst]:.6g} ({binding[worst]})")
            self.stats.repairs += 1
        self._commit(k, x, smp)
        return True

    def _commit(self, g: int, x, smp: _Sampled) -> None:
        w, st = self.window, self.stats
        n = int(sum(smp.per_block[:g])) + (1 if smp.end and g == len(w) - 1 else 0)
        o = 0 if self._prev is None else 1
        u, s, v, allowed, binding, kappa, chord, _ = smp.check
        if n:
            sl = slice(o, o + n)
            steps = slice(0, o + n - 1)
            ds = np.diff(s)[steps]
            keep = (v[1:o + n] >= FLUCTUATION_MIN_FEED_FRACTION * self.limits.feedrate) & (ds > 0)
            ds_act = self.chain.length_between(u[:-1][steps][keep], u[1:o + n][keep])
            fl = np.abs(ds_act - ds[keep]) / ds[keep]
            self._fig.add(v[sl], smp.a[:n], smp.j[:n],
                          centripetal_acceleration(v[sl], kappa[sl], self.limits.feedrate), chord[steps], fl)
            pts = smp.points[sl]
            if pts.shape[1] == 2:
                pts = np.hstack([pts, np.zeros((n, 1))])
            self._out.append((smp.k[:n], u[sl], pts, s[sl], v[sl], smp.a[:n], smp.j[:n]))
            self._out_n += n
            self._prev = (int(smp.k[n - 1]), s[o + n - 1], v[o + n - 1], smp.a[n - 1], smp.j[n - 1],
                          u[o + n - 1], pts[-1])
        if self.la.keep_records:
            for i in range(g):
                p = smp.profiles[i]
                self.blocks.append(Block(index=len(self.blocks), u_start=w.u[i], u_end=w.u[i + 1],
                                         length=float(p.length), v_start=float(p.v_start), v_end=float(p.v_end),
                                         duration=float(p.duration), profile_type=p.type_code,
                                         start_reason=w.reason[i], end_reason=w.reason[i + 1]))
                lowered = ("forward scan" if x.lowered_by_forward[i + 1] else
                           "backward scan" if x.lowered_by_backward[i + 1] else None)
                self.junctions.append(Junction(u=w.u[i + 1], s=w.s[i + 1], speed_limit=float(w.limit[i + 1]),
                                               speed=float(x.speeds[i + 1]), reason=w.reason[i + 1],
                                               lowered_by=lowered))
        st.commits += 1
        st.max_lookahead_length = max(st.max_lookahead_length, self.chain.s_end - w.s[0])
        st.max_window_junctions = max(st.max_window_junctions, len(w))
        st.max_pieces_held = max(st.max_pieces_held, len(self.chain.pieces))
        if smp.end and g == len(w) - 1:
            self.finished = True
        w.commit(g, float(x.speeds[g]), smp.clocks[g])
        self._cache = {key: val for key, val in self._cache.items() if key[0] >= w.u[0]}
        if self._prev is not None:
            self.chain.drop_before_u(self._prev[5])
            self.cursor.note(self._prev[1])

    # -- output ---------------------------------------------------------------------------------------
    def _chunk(self, n: int, last: bool) -> SampleChunk:
        parts, taken = [], 0
        while taken < n:
            head = self._out[0]
            need = n - taken
            if head[0].size <= need:
                parts.append(head)
                self._out.pop(0)
                taken += head[0].size
            else:
                parts.append(tuple(a[:need] for a in head))
                self._out[0] = tuple(a[need:] for a in head)
                taken = n
        k, u, pts, s, v, a, j = (np.concatenate([p[i] for p in parts]) for i in range(7))
        self._out_n -= n
        return SampleChunk(k0=int(k[0]), t=np.round(k * self.period, 12), u=u, points=pts, s=s, v=v, a=a,
                           j=j, last=last)

    def __iter__(self):
        t0 = time.perf_counter()
        first = self.la.first_chunk_samples
        self._size = int(self.la.chunk_samples if first is None else first)
        if self.start is not None:
            from .retime import begin
            begin(self, self.start)
            yield from self._ready(t0)
        while not self.finished:
            if not self._step():
                if self.cursor.done:
                    raise PlanningError("look-ahead: the whole curve is in the window and nothing "
                                        "could be committed (scanning did not settle)")
                w = self.window
                if (w.s[-1] - w.s[0] > self.la.max_lookahead_time * self.limits.feedrate
                        and w.force_decoupling(self.plim) >= 0):
                    self.stats.forced_decouplings += 1
                    continue
                self._extend()
            yield from self._ready(t0)
        if self._out_n:
            yield self._emit(self._out_n, True, t0)
        self.stats.plan_time_s = time.perf_counter() - t0
        k_end, s_end, v_end = self._prev[0], self._prev[1], self._prev[2]
        self.duration, self.u_end, self.end_speed = round(k_end * self.period, 12), float(self._prev[5]), float(v_end)
        self.total_length = float(s_end)
        self.figures = self._fig.figures(self.limits)
        self.end_state = PathState(k=k_end, u=self.u_end, s=float(s_end), v=float(v_end), a=float(self._prev[3]),
                                   j=float(self._prev[4]))

    def _ready(self, t0: float):
        """The chunks that are full (the first may be shorter: first_chunk_samples)."""
        while self._out_n > self._size or (self._out_n == self._size and not self.finished):
            yield self._emit(self._size, False, t0)
            self._size = int(self.la.chunk_samples)

    def _emit(self, n: int, last: bool, t0: float) -> SampleChunk:
        chunk = self._chunk(n, last)
        if chunk.k0 == self._k_first:
            self.stats.first_chunk_s = time.perf_counter() - t0
        return chunk


def plan_lookahead(doc, config: PlannerConfig | None = None, lookahead: LookaheadConfig | None = None, *,
                   start: PathState | None = None, feed_scale: float = 1.0, pieces=None) -> LookaheadPlanner:
    """The windowed planner of a validated curve document (iterate it for the sample chunks); from
    ``start`` (a state of a running motion) with the feed cap ``feed_scale`` x the feedrate if given;
    ``pieces``: a :class:`~.curve_pieces.PieceCache` the job's plans share (None: pieces of its own)."""
    return LookaheadPlanner(doc, config, lookahead, start=start, feed_scale=feed_scale, pieces=pieces)


def collect(chunks) -> Samples:
    """All samples of an iterable of chunks (e.g. a planner) as one :class:`~.plan.Samples`."""
    parts = list(chunks)
    cat = (lambda name: np.concatenate([getattr(c, name) for c in parts]))
    return Samples(t=cat("t"), u=cat("u"), points=cat("points"), s=cat("s"), v=cat("v"), a=cat("a"), j=cat("j"))
