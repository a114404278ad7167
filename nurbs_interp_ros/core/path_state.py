"""A state of a running motion on its path, and the feed scale of a re-timed plan (issue 14).

A :class:`PathState` is one sample already streamed: the windowed planner
(:func:`~nurbs_interp_ros.core.lookahead.plan_lookahead` with ``start=``) continues the motion from
it on the same path. ``feed_scale`` is the feed override: the feed cap is feed_scale x the
document's feedrate; 0 (or below MIN_FEED_SCALE) is a hold (a jerk-limited stop on the path).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

__all__ = ["PathState", "MIN_FEED_SCALE", "REST_TOLERANCE", "capped_limits", "check_feed_scale", "state_of_chunk"]

# A feed scale below this is a hold (0): a feed of a thousandth would only crawl (and a cap of ~0
# makes the plan's blocks and samples unbounded).
MIN_FEED_SCALE = 1e-3

# A state is at rest when |v| <= this x the feedrate and |a| <= this x A_tmax (a hold's end is exact 0).
REST_TOLERANCE = 1e-12


@dataclass(frozen=True)
class PathState:
    """A sample of a running motion, already streamed.

    k: its sample index (time k x T_s); u: curve parameter; s: arc length from u = 0 as the running
    plan's samples [document units]; v [units/s], a [units/s^2], j [units/s^3]: path speed,
    tangential acceleration and jerk.
    """

    k: int
    u: float
    s: float
    v: float
    a: float
    j: float

    def __post_init__(self):
        if isinstance(self.k, bool) or int(self.k) != self.k or self.k < 0:
            raise ValueError(f"k: must be an integer >= 0, got {self.k!r}")
        object.__setattr__(self, "k", int(self.k))
        for name in ("u", "s", "v", "a", "j"):
            x = getattr(self, name)
            if not (isinstance(x, (int, float)) or hasattr(x, "__float__")) or not math.isfinite(float(x)):
                raise ValueError(f"{name}: must be a finite number, got {x!r}")
            object.__setattr__(self, name, float(x))
        if not 0.0 <= self.u <= 1.0:
            raise ValueError(f"u: must be in [0, 1], got {self.u!r}")
        if self.v < 0.0:
            raise ValueError(f"v: a path speed must be >= 0, got {self.v!r}")

    def at_rest(self, feedrate: float, max_acceleration: float) -> bool:
        """v and a zero (to REST_TOLERANCE of the feedrate and of A_tmax)."""
        return abs(self.v) <= REST_TOLERANCE * feedrate and abs(self.a) <= REST_TOLERANCE * max_acceleration


def check_feed_scale(feed_scale) -> float:
    """feed_scale as a float: finite and >= 0 (ValueError naming feed_scale otherwise); below
    MIN_FEED_SCALE it is 0.0 (a hold)."""
    try:
        x = float(feed_scale)
    except (TypeError, ValueError):
        raise ValueError(f"feed_scale: must be a finite number >= 0, got {feed_scale!r}") from None
    if isinstance(feed_scale, bool) or not math.isfinite(x) or x < 0.0:
        raise ValueError(f"feed_scale: must be a finite number >= 0, got {feed_scale!r}")
    return x if x >= MIN_FEED_SCALE else 0.0


def state_of_chunk(chunk, i: int) -> PathState:
    """Sample i of a :class:`~nurbs_interp_ros.core.lookahead.SampleChunk` as a PathState."""
    return PathState(k=chunk.k0 + int(i), u=float(chunk.u[i]), s=float(chunk.s[i]), v=max(float(chunk.v[i]), 0.0),
                     a=float(chunk.a[i]), j=float(chunk.j[i]))


def capped_limits(limits, feed_scale, start) -> tuple:
    """(feed scale, the plan's limits): the document's with feedrate = feed_scale x its feedrate (the
    same object at 1.0 and at a hold); ValueError for a bad feed_scale, a start that is not a
    PathState, or a hold without a start state."""
    scale = check_feed_scale(feed_scale)
    if start is not None and not isinstance(start, PathState):
        raise ValueError(f"start: must be a PathState or None, got {type(start).__name__}")
    if start is None and scale == 0.0:
        raise ValueError("feed_scale: 0 (a hold) needs a start state")
    if scale in (0.0, 1.0):
        return scale, limits
    return scale, dataclasses.replace(limits, feedrate=scale * limits.feedrate)
