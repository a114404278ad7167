"""The planning worker's stage: a queued curve document becomes the job the streamer uses.

``plan_stream_job`` plans it whole (robot.job.plan_joint_job: period check, core plan, IK and
plan checks, as nurbs_plan --robot) with the arc-length table a stop along the path needs, or,
for a curve longer than ``windowed_above_s`` of motion (0: every curve), starts it planned as it
streams in a process of its own (ros.stream_worker.RemoteStreamJob, after its start-up check). Both raise one
of robot.job.REJECTIONS when the job cannot be done as asked.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .realtime import PERIOD
from .stream_worker import RemoteStreamJob

__all__ = ["Job", "plan_stream_job"]


@dataclass(frozen=True)
class Job:
    """A planned job as the streamer uses it: the checked joint job and its curve's arc-length
    table (for a stop along the path), or a windowed job (``stream``) planned as it streams."""

    id: str
    joints: Any            # robot.job.JointJob (None: windowed)
    table: Any             # core.arclength.ArcLengthTable of joints.plan.curve (None: windowed)
    stream: Any = None     # robot.stream_job.StreamJob

    def accepted_status(self) -> dict:
        """The 'accepted' status fields (a windowed job's length and duration come with 'done')."""
        if self.stream is not None:
            return self.stream.accepted_status()
        jj = self.joints
        return dict(blocks=len(jj.plan.blocks), length=jj.plan.total_length * jj.scale,
                    duration=jj.plan.duration, setpoints=int(len(jj.q)), units="m, s")


def plan_stream_job(job_id: str, doc, planner_cfg, robot_cfg, robot, ik, windowed_above_s: float = 0.0,
                    feed_scale: float = 1.0) -> Job:
    """What the planning worker does with a queued document (see the module docstring);
    ``feed_scale``: the feed override a windowed job starts with (whole: always 1)."""
    from nurbs_interp_ros.robot.stream_job import wants_windowed
    if wants_windowed(doc, windowed_above_s):        # planned as it streams, in a process
        return Job(job_id, None, None, RemoteStreamJob(doc, planner_cfg, robot_cfg, PERIOD, feed_scale=feed_scale))
    from nurbs_interp_ros.core.arclength import ArcLengthTable
    from nurbs_interp_ros.robot.job import plan_joint_job
    jj = plan_joint_job(doc, planner_cfg, robot_cfg, period=PERIOD, robot=robot, ik=ik)
    return Job(job_id, jj, ArcLengthTable(jj.plan.curve))
