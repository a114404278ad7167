"""A curve document streamed as it is planned (no files, no ROS): the windowed core plan
(``core.lookahead``), the IK and the plan check ahead of the stream (``stream_ik.JointStream``).

``start_stream_job`` is the start-up: the period check, then the first joint chunk, which the
plan check hands on only once it has checked a path stop's horizon beyond it. Every problem it
finds up to there (a document, planning or joint-plan problem in the first chunk plus the
horizon) raises before any motion, as one of ``robot.job.REJECTIONS``. The rest comes from
:meth:`StreamJob.chunks` while the job streams; a problem found there raises
:class:`~.ik.PlanRejected` (setpoint index, time, joint, reason) or ``PlanningError`` with at
least the horizon of checked setpoints before it, room for the jerk-limited stop along the path.

``wants_windowed`` picks windowed streaming for curves longer than ``min_seconds`` of motion at
the feedrate (estimated from the control polygon's length, which bounds the curve's length for a
non-rational curve); shorter ones are planned whole, as before.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field, replace
from typing import Any, Iterator

import numpy as np

from ..core.curve_pieces import PieceCache
from ..core.lookahead import LookaheadConfig, plan_lookahead
from ..core.path_state import MIN_FEED_SCALE
from .config import RobotConfig
from .ik import PenIk
from .job import check_period
from ..core.lookahead_window import STREAM_CHUNK, STREAM_FIRST_CHUNK
from .model import RobotModel, pen_down_rotation
from .stream_ik import JointChunk, JointStream, StopHorizon, stop_horizon

__all__ = ["StreamJob", "start_stream_job", "wants_windowed", "polygon_seconds"]

# Setpoints of the first chunk and of every later one (core.lookahead: the node's chunking).
FIRST_CHUNK, CHUNK = STREAM_FIRST_CHUNK, STREAM_CHUNK
# Setpoints of the first chunk after a re-timing (feed override, hold, resume): handed on once its
# own setpoints are checked and a path stop from its last one lies on checked path (stream_ik).
RETIME_FIRST_CHUNK = 20
# The job's curve pieces (core.curve_pieces.PieceCache) are kept this many seconds of motion at the
# document's feedrate behind the planning position: a re-timing (at most ~2 s of setpoints behind
# it) continues on the running plan's pieces instead of cutting and segmenting new ones.
PIECE_CACHE_SECONDS = 6.0


def polygon_seconds(doc) -> float:
    """The control polygon's length over the feedrate [s]."""
    pts = np.asarray(doc.control_points, float)
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))) / doc.limits.feedrate


def wants_windowed(doc, min_seconds: float) -> bool:
    """True when the curve is to be streamed as it is planned (see the module docstring)."""
    return polygon_seconds(doc) > float(min_seconds)


@dataclass
class StreamJob:
    """A job being planned as it streams. ``first``: its first joint chunk (checked a horizon
    ahead); :meth:`chunks` yields it and then the rest; ``planner`` describes the motion once
    the last chunk is out (duration, figures, stats).

    Feed override and hold (:meth:`retime`): the rest of the motion is planned again from a
    setpoint already handed on (its sample, and its joints and the one before for the checks'
    differences), with a new feed scale; 0 is a hold (a stop on the path, then the job waits at
    rest: :meth:`chunks` blocks until the next re-timing resumes it, or :meth:`close`). Each
    re-timing starts a new generation (``gen``), carried by every chunk after it."""

    doc: Any
    planner: Any                     # core.lookahead.LookaheadPlanner
    stream: JointStream
    first: JointChunk
    horizon: StopHorizon
    rotation: np.ndarray
    scale: float                     # document length unit -> m
    period: float
    _rest: Iterator[JointChunk] = field(default=None, repr=False)
    planner_cfg: Any = None
    feed_scale: float = 1.0
    gen: int = 0
    held: bool = False
    retimings: int = 0
    cap: float = float("inf")        # feed scale cap found by the joint checks (ros.stream_worker)
    _history: list = field(default_factory=list, repr=False)   # the latest chunks handed on
    _cv: Any = field(default_factory=threading.Condition, repr=False)
    _closed: bool = False
    pieces: Any = None               # core.curve_pieces.PieceCache shared by the job's plans
    _origin: Any = None              # (index, state, before) the current plan was re-timed from

    @property
    def curve(self):
        return self.planner.curve

    @property
    def plan(self):
        """The planner (its ``curve``), where a stop along the path reads a job's plan."""
        return self.planner

    def accepted_status(self) -> dict:
        """The 'accepted' status fields (length and duration are known only at the end)."""
        return {"windowed": True, "horizon_setpoints": self.horizon.setpoints,
                "horizon_length": self.horizon.distance * self.scale, "units": "m, s"}

    def done_status(self) -> dict:
        """The 'done' status fields the windowed plan knows once its last chunk is out."""
        pl = self.planner
        return {"windowed": True, "duration": pl.duration, "length": pl.total_length * self.scale,
                "limits_held": not pl.figures.violations, "replanned": self.retimings}

    # -- chunks ------------------------------------------------------------------------------------
    def next_chunk(self) -> JointChunk | None:
        """The next chunk of the current plan (tagged with its generation), None once it has
        ended (at the curve's end, or at rest for a hold: then ``held``)."""
        with self._cv:
            rest, gen = self._rest, self.gen
        if rest is None:
            return None
        chunk = next(rest, None)
        with self._cv:
            stale = gen != self.gen                   # re-timed while it was planned
            if stale and chunk is not None:
                return replace(chunk, gen=gen)        # the consumer drops it (not its generation)
        if stale:
            return self.next_chunk()
        with self._cv:
            if chunk is None:
                self._rest = None
                self.held = bool(getattr(self.planner, "held", False))
                return None
            if chunk.last and getattr(self.planner, "held", False):
                chunk = replace(chunk, gen=gen, held=True)
            elif gen:
                chunk = replace(chunk, gen=gen)
            self._remember(chunk)
            return chunk

    def chunks(self, until_done: bool = True) -> Iterator[JointChunk]:
        """The first chunk, then the rest, up to the curve's end; with ``until_done`` False (and
        while held) waits after the plan's end for a :meth:`retime` (which may still come for
        setpoints handed on) or close."""
        self._remember(self.first)
        yield self.first
        while True:
            chunk = self.next_chunk()
            if chunk is not None:
                yield chunk
                continue
            with self._cv:
                while self._rest is None and not self._closed and (self.held or not until_done):
                    self._cv.wait(0.5)
                if self._rest is None:
                    return

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._cv.notify_all()

    def _remember(self, chunk: JointChunk, keep: int = 8000) -> None:
        h = self._history
        h.append(chunk)
        while len(h) > 2 and h[-1].k0 - h[1].k0 > keep:
            h.pop(0)

    def undo_retime(self) -> None:
        """Back to the plan before the latest re-timing (whose first chunk could not be planned);
        its stream's generator may be gone (interrupted): re-time after the last setpoint handed
        on at its feed scale and generation to go on with it."""
        with self._cv:
            (self.planner, self.stream, self.gen, self.feed_scale, self.held, self._history,
             self._origin) = self._undo
            self._rest = None
            self.retimings -= 1

    def pause(self, gen: int) -> None:
        """The consumer stopped the job on its path itself (a feed hold made by the node, whose
        rows carry generation ``gen``): plan no more of the current plan; wait, held, for the
        re-timing from the consumer's rest state that resumes it (:meth:`retime` with ``state``),
        or :meth:`close`."""
        with self._cv:
            self._rest, self.held, self.gen = None, True, int(gen)
            self._cv.notify_all()

    def continue_at(self, feed_scale: float, ik: PenIk | None = None) -> dict:
        """Re-time the current plan at ``feed_scale`` (the same generation: the consumer sees a
        continuation) after its last setpoint handed on - or, if none of it has been handed on yet
        (a re-timing's first chunk), from where it began (the state it was re-timed from)."""
        last = self._history[-1] if self._history else None
        if self._origin is None or (last is not None and getattr(last, "gen", 0) == self.gen):
            return self.retime(self.last_handed_on(), feed_scale, self.gen, ik=ik)
        i, state, before = self._origin
        return self.retime(i, feed_scale, self.gen, state, before, ik=ik)

    def last_handed_on(self) -> int:
        """Index of the last setpoint handed on (a re-timing after it changes nothing sent)."""
        last = self._history[-1]
        return last.k0 + len(last) - 1

    def _sample(self, i: int):
        """(samples row (u, s, v, a, j), q) of setpoint i, from the chunks handed on."""
        for c in reversed(self._history):
            if c.k0 <= i < c.k0 + len(c):
                m = i - c.k0
                sm = c.samples
                return (float(sm.u[m]), float(sm.s[m]), float(sm.v[m]), float(sm.a[m]), float(sm.j[m])), c.q[m]
        raise ValueError(f"setpoint {i}: not among the setpoints handed on "
                         f"({self._history[0].k0}..{self._history[-1].k0 + len(self._history[-1]) - 1})")

    def retime(self, i: int, feed_scale: float, gen: int | None = None, state: tuple | None = None,
               before: tuple | None = None, ik: PenIk | None = None, prepared: bool = False) -> dict:
        """Plan the motion again after setpoint ``i`` (handed on already; for a held job any
        index from the hold's end on: it waits there) with cap feed_scale x the feedrate.
        Chunks from i + 1 carry generation ``gen`` (default: one more). ``state`` (u, s, v, a, j
        in document units) and ``before`` (the joints at i - 1 and i) as the consumer has them
        (default: from the chunks handed on); ``prepared`` (a resume planned while held, handed on
        later): its first chunk is a whole one. Returns the state."""
        from ..core.path_state import PathState, check_feed_scale
        scale = check_feed_scale(feed_scale)
        with self._cv:
            last = self._history[-1]
            end = last.k0 + len(last) - 1
            if self._closed:
                raise ValueError("the job is closed")
            if state is None and i > end and not (self.held and self._rest is None):
                raise ValueError(f"setpoint {i}: beyond the last one handed on ({end})")
            if state is not None:
                u, s, v, a, j = state
                state = PathState(k=i, u=u, s=s, v=max(v, 0.0), a=a, j=j)
                before = tuple(np.asarray(x, float) for x in before)
            elif i >= end and self.held:              # at rest at the hold's end
                (u, s, _, _, _), q = self._sample(end)
                state, before = PathState(k=i, u=u, s=s, v=0.0, a=0.0, j=0.0), (q, q)
            else:
                (u, s, v, a, j), q = self._sample(i)
                state = PathState(k=i, u=u, s=s, v=max(v, 0.0), a=a, j=j)
                before = (self._sample(i - 1)[1] if i > self._history[0].k0 else q, q)
            planner = plan_lookahead(self.doc, self.planner_cfg, LookaheadConfig(
                chunk_samples=CHUNK, first_chunk_samples=CHUNK if prepared else RETIME_FIRST_CHUNK,
                keep_records=False),
                start=state, feed_scale=scale, pieces=self.pieces)
            old = self.stream
            lim = self.doc.limits
            horizon = stop_horizon(replace(lim, feedrate=max(scale, state.v / lim.feedrate, MIN_FEED_SCALE) * lim.feedrate))
            # the path the running plan (or the one it re-timed) checked: positions passed there
            trusted = max(old.checked_s, old.trusted_s)
            stream = JointStream(planner, ik or old.ik, old.rotation, old.robot, old.limits, old.period, old.scale,
                                 old.placement, horizon.setpoints, horizon_distance=horizon.distance,
                                 start_index=i + 1, before=before, figures_from=old, trusted_s=trusted,
                                 stop_limits=(lim.max_tangential_acceleration, lim.max_jerk))
            self._undo = (self.planner, self.stream, self.gen, self.feed_scale, self.held, list(self._history),
                          self._origin)
            self._origin = (i, (u, state.s, state.v, state.a, state.j), before)
            self.planner, self.stream, self._rest = planner, stream, iter(stream)
            self.gen = self.gen + 1 if gen is None else int(gen)
            self.feed_scale, self.held, self.retimings = scale, False, self.retimings + 1
            while self._history and self._history[-1].k0 > i:
                self._history.pop()
            self._cv.notify_all()
            return {"u": u, "s": s, "index": i, "feed_scale": scale, "gen": self.gen}


def start_stream_job(doc, planner_cfg, robot_cfg: RobotConfig, *, period: float | None = None,
                     robot: RobotModel | None = None, ik: PenIk | None = None,
                     lookahead: LookaheadConfig | None = None, margin_s: float = 0.25,
                     feed_scale: float = 1.0) -> StreamJob:
    """Period check -> windowed plan -> IK + checks up to the first chunk and, beyond it, the path
    stop from its last setpoint plus ``margin_s`` (raises one of robot.job.REJECTIONS before any
    motion); every later chunk alike (JointStream ``own_stop``)."""
    period = robot_cfg.sim.timestep if period is None else float(period)
    check_period(doc, period)
    robot = robot or RobotModel(robot_cfg.model)
    ik = ik or PenIk(robot, robot_cfg.ik)
    rotation = pen_down_rotation(robot_cfg.placement)
    pieces = PieceCache(PIECE_CACHE_SECONDS * doc.limits.feedrate)
    planner = plan_lookahead(doc, planner_cfg, lookahead or LookaheadConfig(
        chunk_samples=CHUNK, first_chunk_samples=FIRST_CHUNK, keep_records=False),
                             feed_scale=feed_scale, pieces=pieces)
    horizon = stop_horizon(replace(doc.limits, feedrate=max(float(feed_scale), MIN_FEED_SCALE) * doc.limits.feedrate),
                           margin_s)
    scale = float(doc.length_scale_to_m)
    lim = doc.limits
    stream = JointStream(planner, ik, rotation, robot, robot_cfg.limits, period, scale, robot_cfg.placement,
                         horizon.setpoints, horizon_distance=horizon.distance,
                         own_stop=(lim.max_tangential_acceleration, lim.max_jerk,
                                     int(np.ceil(margin_s / period - 1e-9))))
    rest = iter(stream)
    first = next(rest)
    return StreamJob(doc, planner, stream, first, horizon, rotation, scale, period, rest,
                     planner_cfg=planner_cfg, feed_scale=float(feed_scale), pieces=pieces)
