"""Re-timing a running motion on its path (issue 14): feed override, feed hold and resume.

The windowed planner (``lookahead``) started from a :class:`~.path_state.PathState` runs
:func:`begin` before its usual loop:

* **hold** (feed_scale 0): the time-optimal jerk-limited stop from (v, a) to v = a = 0 (Ruckig's
  velocity interface, |a| <= A, |j| <= J), sampled on the period grid; the last sample is the
  first period at or after the stop, exactly the rest state (``held``). A stop that ends at the
  curve's end (to END_RTOL: the running plan's own final brake) ends there, u = 1, not held.
* **resume** (a state at rest): the window starts at the state's u with speed 0, as the normal start.
* **re-timing** (a moving state): a *transition* from (s, v, a) to a junction J ahead, reached at
  a = 0 with a speed v_J, by a 1-DOF Ruckig position-interface trajectory (velocity in [0, cap],
  |a| <= A, |j| <= J; above the cap, the time-optimal brake to the cap comes first,
  :func:`transition_motion`; where that passes a junction before J too fast, a state still
  accelerating ends its acceleration first, :func:`settled_transition_motion`). v_J is at most the junction's speed in
  the backward envelope of the window with the new cap (so the window, started at J with v_J,
  scans feasibly), and the largest such speed, found by bisection, for which every transition
  sample keeps the centripetal and chord-error limits (:func:`~.repair.allowed_speed`) and the
  transition passes the junctions before J within their limits. J is tried from the first
  junction ahead; a "retime" junction is inserted where the velocity-interface change to the cap
  ends, so a transition is at most that long plus a few periods. A run of samples that no speed
  v_J repairs gets a junction of its own (as the planner's repair), and the search is redone.
  A state braking too fast for a junction just ahead (it reaches none at a = 0 below its limit,
  and every transition beyond passes it too fast) brakes on at once to a speed that passes it
  within its limit, and the window goes on from a "retime" junction where that brake ends
  (:func:`.retime_brake.braked_transition`).

The transition's samples are committed as the planner's own (checked, figures), then the window
continues from J as usual.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .jerk_motion import (JerkMotion, natural_speed, ruckig_motion, settled_transition_motion, transition_motion,
                          velocity_change)
from .lookahead_window import BlockClock
from .plan import Block, Junction, PlanningError
from .repair import REPAIR_ABS_FLOOR, REPAIR_DETECT_TOLERANCE, allowed_speed
from .scurve import max_reachable_speed, min_transition_distance
from .segmentation import curvature_grid, junction_speed_limit
from .verify import FLUCTUATION_MIN_FEED_FRACTION, centripetal_acceleration, sample_curvature

__all__ = ["JerkMotion", "ruckig_motion", "backward_envelope", "begin", "TransitionResult"]

# A junction whose reason is one of these has no limit of the curve (the cap only).
_CAP_ONLY = ("split", "retime")
# The inserted "retime" junction lies this many periods at the cap (at least the first chunk's
# samples + 2: the first chunk is the transition's) after the change to the cap.
RETIME_MARGIN_PERIODS = 5
# Bisection on the transition's end speed stops at this relative width.
SPEED_BISECTION_RTOL = 1e-3
ENVELOPE_SHAVE = 1e-9
# A hold whose stop ends within this x the curve's length of its end ends there (u = 1): the running
# plan's own final brake, to rounding.
END_RTOL = 1e-9
# A state braking at the limits to a junction reaches its speed only to rounding: tried this much above.
EDGE_RTOL = 1e-10
# The transition's end speed can brake to this fraction of v^R(kappa) at every point of a dense grid
# ahead (the repair's junctions are at repair_speed_factor = 0.98 x the allowed speed).
DENSE_LIMIT_FACTOR = 0.95
NEAR_JUNCTION_PERIODS = 10


def backward_envelope(w, plim, s_clear: float) -> np.ndarray:
    """Per window junction: the largest speed from which everything ahead (capped limits; unless
    the window reaches the curve's end, a stop at ``s_clear``, up to where the curve has no
    junction but the window's) can still be kept."""
    lim, _ = w._capped_limits(plim)
    if not w.end_reached:
        room = max(s_clear - w.s[-1], 0.0)
        lim[-1] = min(lim[-1], max_reachable_speed(0.0, room, plim.a_max, plim.j_max, plim.v_max)) * (1.0 - ENVELOPE_SHAVE)
    lengths = w.lengths()
    b = lim.copy()
    for i in range(b.size - 2, -1, -1):
        if b[i] > b[i + 1] and lengths[i] < min_transition_distance(b[i + 1], b[i], plim.a_max, plim.j_max):
            b[i] = max_reachable_speed(b[i + 1], lengths[i], plim.a_max, plim.j_max, b[i]) * (1.0 - ENVELOPE_SHAVE)
    return b


@dataclass
class TransitionResult:
    """The transition found: junction index, end speed, motion, samples (k, s, v, a, j, u) with the
    check tuple of :func:`_check` and the search's work."""

    junction: int
    speed: float
    motion: JerkMotion
    samples: tuple
    check: tuple
    attempts: int = 0


def _samples(pl, st, motion: JerkMotion, stop: bool):
    """Samples after the state: times strictly before the end, plus the end sample if ``stop``."""
    T = pl.period
    n = int(np.floor(motion.duration / T))
    if n * T >= motion.duration:
        n -= 1                                   # t_k < duration only
    if stop:
        n += 1
    k = st.k + 1 + np.arange(max(n, 0))
    s, v, a, j = motion.evaluate((k - st.k) * T)
    s = st.s + s
    if not k.size:
        return k, s, v, a, j, np.zeros(0)
    if stop:                                     # the end's u at the motion's own end s (one u(s) for all)
        u = pl.chain.u_of_s(np.append(s[:-1], st.s + motion.s_end))
    else:
        u = pl.chain.u_of_s(s)
    return k, s, v, a, j, u


def _check(pl, st, smp, feed_cap: float):
    """allowed_speed over the state and the samples (the feed cap given); too-fast flags."""
    k, s, v, a, j, u = smp
    uu, vv = np.concatenate([[st.u], u]), np.concatenate([[st.v], v])
    pts = pl.curve(uu)
    lim = dataclasses.replace(pl.limits, feedrate=feed_cap)
    with np.errstate(invalid="ignore"):           # inf x 0 in the unused branch at a standstill step
        chk = allowed_speed(pl.curve, uu, vv, lim, pts)
    too_fast = vv > chk.allowed * (1.0 + REPAIR_DETECT_TOLERANCE) + REPAIR_ABS_FLOOR * pl.limits.feedrate
    too_fast[0] = False
    return uu, vv, pts, chk, too_fast


def _attempt(pl, st, jn: int, v_end: float, feed_cap: float):
    """One transition to junction jn at v_end: ('low', None) if none exists (too short to brake),
    ('high', result) if a limit breaks, ('ok', result)."""
    w, plim = pl.window, pl.plim
    motion = transition_motion(st, plim, v_end, w.s[jn] - st.s)
    if motion is None:
        return "low", None
    inner = [i for i in range(1, jn) if w.reason[i] not in _CAP_ONLY]
    if inner:
        at = np.array([w.s[i] - st.s for i in inner])
        limit = np.array([w.limit[i] for i in inner]) * (1.0 + REPAIR_DETECT_TOLERANCE)
        if np.any(motion.speed_at_distance(at) > limit):
            # a state accelerating towards a junction too near to reach at a = 0: end the
            # acceleration first (as the running plan passes it), then on to junction jn
            motion = settled_transition_motion(st, plim, v_end, w.s[jn] - st.s)
            if motion is None or np.any(motion.speed_at_distance(at) > limit):
                return "high", None
    smp = _samples(pl, st, motion, stop=False)
    chk = _check(pl, st, smp, feed_cap)
    res = TransitionResult(junction=jn, speed=v_end, motion=motion, samples=smp, check=chk)
    return ("high" if np.any(chk[-1]) else "ok"), res


def _best_speed(pl, st, jn: int, v_hi: float, feed_cap: float):
    """The transition to junction jn with the largest end speed <= v_hi that keeps the limits (None
    if there is none) and the last failed attempt that broke a sample limit."""
    # Ruckig finds no motion where the junction is nearer than the shortest change to (v_end, 0):
    # the end speed is too low below the speed a -> 0 at once gives, too high above it
    natural = natural_speed(st, pl.plim.j_max)
    verdict, res = _attempt(pl, st, jn, v_hi, feed_cap)
    if verdict == "low" and v_hi <= natural:   # on the edge (a running plan's brake to this junction): rounding
        verdict, res = _attempt(pl, st, jn, v_hi * (1.0 + EDGE_RTOL), feed_cap)
        if verdict == "low":
            return None, None
    if verdict == "ok":
        return res, None
    failed, best, lo, hi = res, None, 0.0, v_hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        verdict, r = _attempt(pl, st, jn, mid, feed_cap)
        if verdict == "ok":
            best, lo = r, mid
        elif verdict == "low" and mid < natural:
            lo = mid
        else:
            hi, failed = mid, (r if r is not None else failed)
        if (best is not None and hi - lo <= SPEED_BISECTION_RTOL * hi) or hi < SPEED_BISECTION_RTOL * v_hi:
            break
    return best, failed


def _feed_cap_during(pl, st) -> float:
    """The speed the transition may reach: the cap, or the rise still forced by a > 0 above it."""
    return max(pl.plim.v_max, st.v + max(st.a, 0.0) ** 2 / (2.0 * pl.plim.j_max)) * (1.0 + 1e-9)


def _dense_limits(pl, s_lo: float, s_hi: float):
    """(s, limit) on a grid of half a period's step at the cap: DENSE_LIMIT_FACTOR x v^R(kappa), but
    not below min(v^R, the limit of a window junction within NEAR_JUNCTION_PERIODS steps at the cap)
    (next to a critical point the plan is at its limit, which no repair lowers)."""
    step = 0.5 * pl.plim.v_max * pl.period
    s = np.linspace(s_lo, s_hi, max(int(np.ceil((s_hi - s_lo) / step)) + 1, 2))
    vr = junction_speed_limit(sample_curvature(pl.curve, pl.chain.u_of_s(s, approx=True)), pl.limits)
    w = pl.window
    near = np.zeros(s.size)
    for sj, lj in zip(w.s[1:], w.limit[1:]):
        m = np.abs(s - sj) <= 2.0 * step * NEAR_JUNCTION_PERIODS
        near[m] = np.maximum(near[m], lj)
    return s, np.maximum(DENSE_LIMIT_FACTOR * vr, np.minimum(vr, near))


def _dense_bound(dense, s_j: float, v_hi: float, plim) -> float:
    """The largest end speed <= v_hi at s_j that can still brake, in one block, to the dense limit
    of every grid point ahead (so the window's repairs after the junction cannot need it lower)."""
    s, lim = dense
    m = (s > s_j) & (lim < v_hi)
    for x, c in zip(s[m], lim[m]):
        if c < v_hi and min_transition_distance(c, v_hi, plim.a_max, plim.j_max) > x - s_j:
            v_hi = max_reachable_speed(c, x - s_j, plim.a_max, plim.j_max, v_hi) * (1.0 - ENVELOPE_SHAVE)
    return v_hi


def _settled(pl) -> float:
    """Arc length up to which the window holds every junction (as the planner's _extend)."""
    if not pl.chain.pieces:
        return -np.inf
    piece = pl.chain.pieces[-1]
    return float(pl.chain.s_of_u(curvature_grid(pl.cfg.curvature_samples, piece.i1 - 1, piece.i1))[0])


def _first_chunk(pl) -> int:
    """Samples of the planner's first chunk."""
    first = pl.la.first_chunk_samples
    return int(pl.la.chunk_samples if first is None else first)


def find_transition(pl, st) -> TransitionResult:
    """The transition of a moving state into the window (module docstring)."""
    w, plim = pl.window, pl.plim
    cap = plim.v_max
    feed_cap = _feed_cap_during(pl, st)
    change = velocity_change(st, plim, cap)
    margin = max(RETIME_MARGIN_PERIODS, _first_chunk(pl) + 2) * cap * pl.period
    reach = (change.s_end if change is not None else 0.0) + margin
    s_r = st.s + reach
    while not w.end_reached and _settled(pl) < s_r + 1.5 * pl.stats.braking_distance:
        pl._extend()
    clear = w.s[-1] if w.end_reached else _settled(pl)
    dense = _dense_limits(pl, st.s, min(clear, s_r + 1.5 * pl.stats.braking_distance))
    if s_r < clear - cap * pl.period and min(abs(x - s_r) for x in w.s) > 2.0 * cap * pl.period:
        w.insert(float(pl.chain.u_of_s(np.array([s_r]))[0]), s_r, cap, "retime")
    from .retime_brake import braked_transition, too_fast_ahead
    attempts, relaxed, need = 0, False, _first_chunk(pl)
    if too_fast_ahead(pl, st):                       # (the search below would fail at every junction)
        braked = braked_transition(pl, st, feed_cap, dense, clear)
        if braked is not None:
            braked.attempts = 1
            return braked
    for _ in range(pl.cfg.max_repair_iterations + 2):
        env = backward_envelope(w, plim, clear)
        last = next((i for i in range(1, len(w)) if w.s[i] >= s_r), len(w) - 1)
        failed = short = None
        for jn in range(1, min(last + 3, len(w))):
            attempts += 1
            best, f = _best_speed(pl, st, jn, _dense_bound(dense, w.s[jn], float(env[jn]), plim), feed_cap)
            # a transition shorter than the first chunk is taken only if no later junction has one
            if best is not None and (best.samples[0].size >= need or jn == len(w) - 1):
                best.attempts = attempts
                return best
            short, failed = short or best, failed or f
        if short is not None:
            short.attempts = attempts
            return short
        i = -1
        if failed is not None:
            uu, vv, pts, chk, too_fast = failed.check
            i = int(np.argmax(np.where(too_fast, vv / np.maximum(chk.allowed, 1e-300), -np.inf)))
        if i < 0 or min(abs(x - uu[i]) for x in w.u) <= 1e-12 or uu[i] <= w.u[0]:
            braked = None if relaxed else braked_transition(pl, st, feed_cap, dense, clear)
            if braked is not None:
                braked.attempts = attempts + 1
                return braked
            if relaxed:
                break
            relaxed, dense = True, (np.zeros(0), np.zeros(0))     # last resort: the window's junctions only
            continue
        w.insert(float(uu[i]), float(pl.chain.s_of_u(uu[i])[0]), pl.cfg.repair_speed_factor * float(chk.allowed[i]), f"added: {chk.binding[i]}")
        pl.stats.repairs += 1
    raise PlanningError(f"re-timing: no transition from u = {st.u:.9f} (v = {st.v:.6g}, a = {st.a:.6g}) "
                        f"into the plan at feed cap {cap:.6g} keeps the limits")


# -- committing samples that are not the window's ------------------------------------------------
def commit_samples(pl, st, smp, chk) -> None:
    """Append samples (after the state) to the planner's output as committed, with figures."""
    k, s, v, a, j, u = smp
    n = k.size
    if not n:
        return
    uu, vv, pts, check, _ = chk
    ss = np.concatenate([[st.s], s])
    ds = np.diff(ss)
    keep = (vv[1:] >= FLUCTUATION_MIN_FEED_FRACTION * pl.limits.feedrate) & (ds > 0)
    ds_act = pl.chain.length_between(uu[:-1][keep], uu[1:][keep])
    fl = np.abs(ds_act - ds[keep]) / ds[keep]
    # the feedrate figure is the cap's: a brake from above the cap is above it by design
    pl._fig.add(np.minimum(v, pl.limits.feedrate), a, j, centripetal_acceleration(v, check.kappa[1:], pl.limits.feedrate), check.chord, fl)
    p = pts[1:]
    if p.shape[1] == 2:
        p = np.hstack([p, np.zeros((n, 1))])
    pl._out.append((k, u, p, s, v, a, j))
    pl._out_n += n
    pl._prev = (int(k[-1]), s[-1], v[-1], a[-1], j[-1], u[-1], p[-1])


def _stop(pl, st) -> JerkMotion:
    plim = pl.plim
    m = velocity_change(st, plim, 0.0)
    if m is None:                                  # pragma: no cover - the velocity interface always solves
        raise PlanningError(f"hold: no jerk-limited stop from v = {st.v!r}, a = {st.a!r}")
    return m


def begin(pl, st) -> None:
    """Set the planner up to continue from state ``st`` (hold, resume or re-timing)."""
    w, plim = pl.window, pl.plim
    pl._prev = (st.k, st.s, st.v, st.a, st.j, st.u, None)
    top = max(plim.v_max, st.v)
    ahead = 3.0 * min_transition_distance(top, 0.0, plim.a_max, plim.j_max) + (pl.la.chunk_samples + 2) * top * pl.period
    pl.cursor.seek(st.u, st.s, ahead)
    pl.junctions[:] = [Junction(u=st.u, s=st.s, speed_limit=st.v, speed=st.v, reason="start")]
    rest = st.at_rest(pl.limits.feedrate, pl.limits.max_tangential_acceleration)
    if st.u == 1.0:                                  # at the curve's end: one sample there at rest
        pl._extend()
        smp = (np.array([st.k + 1]), np.array([st.s]), np.zeros(1), np.zeros(1), np.zeros(1), np.ones(1))
        commit_samples(pl, st, smp, _check(pl, st, smp, _feed_cap_during(pl, st)))
        pl.finished = True
        return
    if pl.feed_scale == 0.0:
        stop = _stop(pl, st) if not rest else None
        d = stop.s_end if stop is not None else 0.0
        while pl.chain.pieces == [] or (not pl.chain.pieces[-1].last and pl.chain.s_end < st.s + d):
            pl._extend()
        s_end, tol = pl.chain.s_end, END_RTOL * max(pl.chain.s_end, 1.0)
        ends = pl.chain.pieces[-1].last and st.s + d >= s_end - tol
        if ends and st.s + d > s_end + tol:
            raise PlanningError(f"hold: the shortest stop from u = {st.u:.9f} (v = {st.v:.6g}, a = {st.a:.6g}) "
                                f"passes the curve's end by {st.s + d - s_end:.6g}")
        motion = stop or JerkMotion(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), 0.0, 0.0, 0.0)
        smp = _samples(pl, st, motion, stop=True)
        if smp[0].size == 0:                         # at rest already: one sample at rest
            smp = (np.array([st.k + 1]), np.array([st.s]), np.zeros(1), np.zeros(1), np.zeros(1), np.array([st.u]))
        if ends:                                     # the stop is the running plan's end (to rounding)
            smp[1][-1], smp[5][-1] = s_end, 1.0
        commit_samples(pl, st, smp, _check(pl, st, smp, _feed_cap_during(pl, st)))
        pl.held, pl.finished = not ends, True
        return
    w.clock = BlockClock(st.k, 0.0)
    if rest:
        w.v0, w.limit[0] = 0.0, 0.0
        return
    tr = find_transition(pl, st)
    jn = tr.junction
    if w.end_reached and jn == len(w) - 1:           # the transition is the motion to the end
        smp = _samples(pl, st, tr.motion, stop=True)
        smp[1][-1], smp[5][-1] = w.s[-1], 1.0
        tr.samples, tr.check, pl.finished = smp, _check(pl, st, smp, _feed_cap_during(pl, st)), True
    commit_samples(pl, st, tr.samples, tr.check)
    pl.stats.transition_attempts, pl.stats.transition_end = tr.attempts, (w.u[jn], tr.speed, tr.motion.duration)
    if pl.la.keep_records:
        pl.blocks.append(Block(index=0, u_start=st.u, u_end=w.u[jn], length=w.s[jn] - st.s, v_start=st.v,
                               v_end=tr.speed, duration=tr.motion.duration, profile_type="retime transition",
                               start_reason="start", end_reason=w.reason[jn]))
        pl.junctions.append(Junction(u=w.u[jn], s=w.s[jn], speed_limit=float(w.limit[jn]), speed=tr.speed,
                                     reason=w.reason[jn]))
    if not pl.finished:
        w.commit(jn, tr.speed, BlockClock(st.k, 0.0).advanced(tr.motion.duration, pl.period))
        pl.chain.drop_before_u(pl._prev[5])
