"""The braked transition of a re-timing (core.retime, issue 14): a state too fast for a junction
just ahead of it - the cruise or the stop of a bridge made in the node before a tight corner
(ros.stream_bridge), which keeps the curvature's limits at its rows, not the plan's junctions -
cannot reach that junction at a = 0 below its limit, and every transition to the junctions
beyond passes it too fast. It brakes on at once instead, and the window goes on from where that
brake ends."""
from __future__ import annotations

import numpy as np

from .jerk_motion import natural_speed, velocity_change
from .repair import REPAIR_DETECT_TOLERANCE
from .retime import (_CAP_ONLY, SPEED_BISECTION_RTOL, TransitionResult, _check, _dense_bound, _samples,
                     backward_envelope)
from .scurve import min_transition_distance

__all__ = ["braked_transition", "too_fast_ahead"]

# braked_transition: where the samples of the fastest brake that passes the junctions break a limit
# (at a junction's limit, to rounding), a speed this much lower (relative) is near enough.
BRAKE_SAMPLES_RTOL = 1e-2


def braked_transition(pl, st, feed_cap: float, dense, clear: float) -> TransitionResult | None:
    """A state too fast for a junction just ahead (as the cruise or the stop of a bridge made in the
    node before a tight corner, ros.stream_bridge) reaches none at a = 0 below its limit, and
    every transition to the junctions beyond passes it too fast. It brakes on at once instead
    (Ruckig's velocity interface) to the largest speed v_b whose brake passes every junction on
    the way within its limit and keeps the sample limits; a "retime" junction is inserted where
    the brake ends (at a = 0, speed v_b), from which the window can go on (v_b within its
    backward envelope and the dense limits ahead). The bisection on v_b tests all but the
    samples first; they are tested at the speed found, and only where they fail bisected on too.
    None if no such brake ends before ``clear``."""
    w, plim = pl.window, pl.plim
    natural = natural_speed(st, plim.j_max)
    if natural <= 0.0:
        return None
    inner = [i for i in range(1, len(w)) if w.reason[i] not in _CAP_ONLY]
    env = backward_envelope(w, plim, clear)

    def brake(v_b: float):
        """The brake to v_b if it ends before ``clear``, passes the junctions on the way and the
        window can go on from its end."""
        m = velocity_change(st, plim, v_b)
        end = st.s + m.s_end if m is not None else np.inf
        if m is None or end >= clear - plim.v_max * pl.period:
            return None
        passed = [i for i in inner if w.s[i] <= end]
        if passed and np.any(m.speed_at_distance(np.array([w.s[i] - st.s for i in passed]))
                             > np.array([w.limit[i] for i in passed]) * (1.0 + REPAIR_DETECT_TOLERANCE)):
            return None
        n = next((i for i in range(1, len(w)) if w.s[i] > end), None)
        if n is None or min(abs(x - end) for x in w.s) <= 1e-9 * max(end, 1.0):
            return None
        if v_b > env[n] and min_transition_distance(env[n], v_b, plim.a_max, plim.j_max) > w.s[n] - end:
            return None
        return m if v_b <= _dense_bound(dense, end, v_b, plim) else None

    def keeps(m):
        """(samples, check) if the brake's samples keep the limits, else None."""
        smp = _samples(pl, st, m, stop=False)
        chk = _check(pl, st, smp, feed_cap)
        return None if np.any(chk[-1]) else (smp, chk)

    def largest(test, hi: float, rtol: float = SPEED_BISECTION_RTOL):
        """(result, v_b): the largest v_b <= hi that ``test`` passes (hi first, then a few steps
        down, then bisection to ``rtol``), or None."""
        r = test(hi)
        if r is not None:
            return r, hi
        best, lo = None, 0.0
        for f in (0.995, 0.98, 0.9, 0.5):
            r = test(f * hi)
            if r is not None:
                best, lo = (r, f * hi), f * hi
                break
            hi = f * hi
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            r = test(mid)
            if r is not None:
                best, lo = (r, mid), mid
            else:
                hi = mid
            if best is not None and hi - lo <= rtol * hi:
                break
        return best

    def both(v_b: float):
        m = brake(v_b)
        found = keeps(m) if m is not None else None
        return None if found is None else (m, *found)

    fast = largest(brake, natural)               # no samples yet (cheap)
    if fast is None:
        return None
    found = keeps(fast[0])
    best = ((fast[0], *found), fast[1]) if found is not None else largest(both, fast[1], BRAKE_SAMPLES_RTOL)
    if best is None:
        return None
    (m, smp, chk), v_b = best
    end = st.s + m.s_end
    jn = w.insert(float(pl.chain.u_of_s(np.array([end]))[0]), end, v_b, "retime")
    return TransitionResult(junction=jn, speed=v_b, motion=m, samples=smp, check=chk)


def too_fast_ahead(pl, st) -> bool:
    """The state cannot brake to the limit of the next junction of the curve before it (Ruckig's
    velocity interface): every transition passes it braking (braked_transition)."""
    w, plim = pl.window, pl.plim
    c = next((i for i in range(1, len(w)) if w.reason[i] not in _CAP_ONLY), None)
    if c is None or w.limit[c] >= natural_speed(st, plim.j_max):
        return False
    m = velocity_change(st, plim, float(w.limit[c]))
    return m is not None and m.s_end > w.s[c] - st.s
