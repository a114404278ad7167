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

from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from ..core.lookahead import LookaheadConfig, plan_lookahead
from .config import RobotConfig
from .ik import PenIk
from .job import check_period
from .model import RobotModel, pen_down_rotation
from .stream_ik import JointChunk, JointStream, StopHorizon, stop_horizon

__all__ = ["StreamJob", "start_stream_job", "wants_windowed", "polygon_seconds"]

# Setpoints of the first chunk: the start-up check solves and checks it plus a path stop's
# horizon (~0.5 s) beyond it before any motion, so a short first chunk starts the job sooner
# (1000 -> 600 IK solves before the first setpoint with 500-setpoint chunks).
FIRST_CHUNK = 100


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
    the last chunk is out (duration, figures, stats)."""

    doc: Any
    planner: Any                     # core.lookahead.LookaheadPlanner
    stream: JointStream
    first: JointChunk
    horizon: StopHorizon
    rotation: np.ndarray
    scale: float                     # document length unit -> m
    period: float
    _rest: Iterator[JointChunk] = field(default=None, repr=False)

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
                "limits_held": not pl.figures.violations}

    def chunks(self) -> Iterator[JointChunk]:
        yield self.first
        yield from self._rest


def start_stream_job(doc, planner_cfg, robot_cfg: RobotConfig, *, period: float | None = None,
                     robot: RobotModel | None = None, ik: PenIk | None = None,
                     lookahead: LookaheadConfig | None = None, margin_s: float = 0.25) -> StreamJob:
    """Period check -> windowed plan -> IK + checks up to the first chunk and a path stop's
    horizon beyond it (raises one of robot.job.REJECTIONS before any motion)."""
    period = robot_cfg.sim.timestep if period is None else float(period)
    check_period(doc, period)
    robot = robot or RobotModel(robot_cfg.model)
    ik = ik or PenIk(robot, robot_cfg.ik)
    rotation = pen_down_rotation(robot_cfg.placement)
    planner = plan_lookahead(doc, planner_cfg, lookahead or LookaheadConfig(first_chunk_samples=FIRST_CHUNK,
                                                                            keep_records=False))
    horizon = stop_horizon(doc.limits, margin_s)
    scale = float(doc.length_scale_to_m)
    stream = JointStream(planner, ik, rotation, robot, robot_cfg.limits, period, scale, robot_cfg.placement,
                         horizon.setpoints, horizon_distance=horizon.distance)
    rest = iter(stream)
    first = next(rest)
    return StreamJob(doc, planner, stream, first, horizon, rotation, scale, period, rest)
