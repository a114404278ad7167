"""The end of a streamed job: the sim's confirmation and the figures of its terminal
planner_status (done, cancelled, failed).

``end_of_job``: a job that streamed to its end is ``done`` only when the sim confirms it
(ros.watch.confirm_end: drive_status ``last_played_stamp_ns`` equals the last streamed stamp and
the measured pen tip ends at C(1) within ``end_tolerance``), else ``failed`` saying what was not
confirmed; a watch failure (feedback lost, drive fault) during the stream or the wait is
``failed`` with its reason and ``detected_ns``; a problem the check found ahead of a windowed
job's stream (ros.stream_feed) is ``failed`` with where it lies; a cancel is ``cancelled``.
"""
from __future__ import annotations

import gc
import time
import traceback
from dataclasses import dataclass

import numpy as np

from .realtime import PERIOD_NS, percentiles
from .watch import confirm_end


@dataclass(frozen=True)
class StreamRecord:
    """What the streamer did.

    Attributes
    ----------
    sent_at : list of int
        perf_counter_ns of each publish.
    t0, w0 : int
        Deadline (perf_counter_ns) and stamp (system time) of setpoint 0 [ns].
    n_app, n_sent, n_feed : int
        Approach setpoints planned; setpoints and feed messages published.
    last : tuple or None
        ``(k, q, qd, feed)`` of the last published setpoint.
    cancelled : bool
    """

    sent_at: list
    t0: int
    w0: int
    n_app: int
    n_sent: int
    n_feed: int
    last: tuple | None
    cancelled: bool


def ahead_status(problem: Exception, stopped: bool) -> dict:
    """The 'failed' status fields of a problem found ahead of the stream: ``reason`` and
    ``ahead`` (the curve setpoint index, time, joint, check reason, value and limit)."""
    where = {k: getattr(problem, k) for k in ("index", "time", "joint", "reason", "value", "limit")
             if hasattr(problem, k)}
    note = "stopped along the path before it" if stopped else "no stop along the path fitted"
    return {"reason": f"ahead of the stream: {type(problem).__name__}: {problem}; {note}", "ahead": where}


def job_result(robot, doc, n_curve: int | None, feedback, placement, rec: StreamRecord,
               delay_ns: int, settle_s: float, drive0: dict, ended_early: bool) -> dict:
    """Setpoints, stamps, end point, timing percentiles, contour error of the tool poses and
    the sim's counters over the job (``drive0``: drive_status when it started), the counts
    published. ``n_curve``: the curve's setpoints (None: a windowed job, counted as streamed);
    ``ended_early``: cancelled or stopped for a problem ahead (no curve count)."""
    last_stamp = rec.w0 + (rec.n_sent - 1) * PERIOD_NS
    sent = np.array(rec.sent_at, np.int64)
    lateness = (sent - (rec.t0 + np.arange(len(sent)) * PERIOD_NS)) * 1e-6
    period_err = np.abs(np.diff(sent) - PERIOD_NS) * 1e-6
    curve_start = rec.w0 + rec.n_app * PERIOD_NS
    ce = feedback.contour_error(doc, placement, curve_start + delay_ns,
                                last_stamp + delay_ns + int(settle_s * 1e9))
    drive = dict(feedback.drive)
    if drive0.get("held_cycles") is not None and drive.get("held_cycles") is not None:
        ce["sim_held_cycles"] = int(drive["held_cycles"] - drive0["held_cycles"])
        ce["sim_skipped_late"] = int(drive["skipped_late"] - drive0["skipped_late"])
        ce["sim_received"] = int(drive["received"] - drive0["received"])
    if drive.get("stamp_ns") is not None and drive.get("published_through_ns") is not None:
        # how far the sim's clock ran behind the system clock at its last drive_status (a sim
        # that cannot keep up plays every setpoint later: confirm_end waits on its clock)
        ce["sim_clock_behind_ms"] = (int(drive["stamp_ns"]) - int(drive["published_through_ns"])) * 1e-6
    last = rec.last
    fk = None if last is None else last[3]
    return dict(
        setpoints=rec.n_sent, approach_setpoints=rec.n_app,
        curve_setpoints=None if ended_early else int(min(max(rec.n_sent - rec.n_app, 0),
                                                         n_curve if n_curve is not None else rec.n_sent)),
        first_stamp_ns=rec.w0, last_stamp_ns=last_stamp if rec.n_sent else None,
        u_end=None if fk is None else float(fk[0]),
        end_speed=None if fk is None else float(fk[2]),
        end_point=None if last is None else
        robot.pen_positions(np.asarray(last[1])[None])[0].tolist(),
        period_error_ms=percentiles(period_err), lateness_ms=percentiles(lateness),
        late_setpoints=int(np.sum(lateness > 1.0)), **ce,
        published={"joint_setpoints": rec.n_sent, "tool_setpoint": rec.n_sent, "feed": rec.n_feed})


def end_of_job(node, job, rec: StreamRecord, c1, failure: str | None, detected_ns: int | None,
               drive0: dict, ran_out: bool, ahead: Exception | None = None) -> tuple[str, dict]:
    """The terminal state and fields of a job ``node`` (planner_node) streamed as ``rec``.

    ``job``: ros.planning.Job (whole: ``joints``; windowed: ``stream``); ``c1`` (3,): C(1) in the
    base frame; ``failure``/``detected_ns``: a watch failure during the stream; ``drive0``:
    drive_status when it started; ``ran_out``: no stop fitted (a cancel ran to the curve's end,
    or a problem ahead had no stop before it); ``ahead``: the problem found ahead of a windowed
    job's stream, which ended it."""
    p, fb = node.params, node.feedback
    jj, sj = job.joints, job.stream
    doc = sj.doc if sj is not None else jj.doc
    ended_early = rec.cancelled or ahead is not None
    last_stamp = rec.w0 + (rec.n_sent - 1) * PERIOD_NS
    settle = float(p["feedback_settle"])
    # the sim plays a setpoint play_delay after its stamp (its jitter buffer)
    delay = int(float(fb.drive.get("play_delay_ms") or 0.0) * 1e6)
    conf = None
    if failure is None and rec.n_sent:
        conf = confirm_end(fb, node.watch, last_stamp,
                           last_stamp + delay + int((settle + 0.25) * 1e9),
                           int(float(p["confirm_timeout"]) * 1e9),
                           None if ended_early else c1, float(p["end_tolerance"]))
        failure = conf.failure
        if failure is not None and not failure.startswith("not confirmed"):
            detected_ns = time.time_ns()
    fb.collect(False)
    gc.enable()
    result = job_result(node.robot, doc, None if sj is not None else len(jj.q), fb,
                        node.robot_cfg.placement, rec, delay, settle, drive0, ended_early)
    if conf is not None:
        result.update(sim_last_played_stamp_ns=conf.last_played_stamp_ns,
                      end_error_mm=None if conf.end_error_m is None else conf.end_error_m * 1e3)
    if failure is not None:
        return "failed", dict(reason=failure, detected_ns=detected_ns, **result)
    if ahead is not None:
        if not isinstance(ahead, node.rejections):      # a bug: its traceback in the log
            node.log.error(f"job {job.id!r} failed ahead of the stream: " + "".join(
                traceback.format_exception(type(ahead), ahead, ahead.__traceback__)))
        return "failed", dict(**ahead_status(ahead, not ran_out), **result)
    if rec.cancelled:
        if ran_out:
            result["note"] = "stop distance reached the curve's end: ran to the end"
        return "cancelled", dict(reason=node.jobs.cancel_reason, **result)
    if sj is not None:
        result.update(sj.done_status())
    return "done", result
