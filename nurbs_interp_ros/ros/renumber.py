"""Renumbering the setpoints of a generation of a windowed job's chunks (ros.stream_feed): a
resume of a job held at rest whose first chunk came after the streamer passed the setpoint it
was asked after goes in later, its chunks and the problems found ahead in them numbered as the
stream numbers them."""
from __future__ import annotations

__all__ = ["shifted", "shifted_problem"]


def shifted(chunk, d: int):
    """``chunk`` with its setpoints numbered ``d`` later."""
    import copy
    import dataclasses
    if dataclasses.is_dataclass(chunk):
        return dataclasses.replace(chunk, k0=chunk.k0 + d)
    out = copy.copy(chunk)
    out.k0 = chunk.k0 + d
    return out


def shifted_problem(exc: Exception, d: int) -> Exception:
    """A problem found ahead, its setpoint index numbered as the stream numbers it (``d`` later)."""
    from nurbs_interp_ros.robot.ik import PlanRejected
    if not d or not isinstance(exc, PlanRejected):
        return exc
    return PlanRejected(exc.index + d, exc.time, exc.joint, exc.reason, exc.value, exc.limit, exc.detail)
