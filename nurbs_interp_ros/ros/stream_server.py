"""What runs in the planning process of ros.stream_worker: one job after another, each a
robot.stream_job.StreamJob whose chunks go to the node as it takes them (``credit`` chunks
ahead), re-timed when the node asks (feed override, hold, resume), with its problems sent back as
the same kind of exception (or its fields). Messages carry the job's number."""
from __future__ import annotations

import pickle
import time
import traceback

__all__ = ["serve"]

def _pack(chunk, timing: dict | None = None) -> dict:
    """A chunk as it crosses the pipe; ``timing``: the first chunk of a re-timing carries where
    its time went (see _serve_chunks)."""
    sm = chunk.samples
    return {"k0": chunk.k0, "t": chunk.t, "q": chunk.q, "targets": chunk.targets, "last": chunk.last,
            "u": sm.u, "s": sm.s, "v": sm.v, "a": sm.a, "j": sm.j, "gen": chunk.gen, "held": chunk.held,
            "timing": timing}


def _problem(exc: BaseException):
    """The exception as it can cross the pipe: itself if it pickles, else its PlanRejected fields."""
    try:
        back = pickle.loads(pickle.dumps(exc))
        if type(back) is type(exc) and str(back) == str(exc):
            return ("object", exc)
    except Exception:  # noqa: BLE001 - not picklable: sent as fields
        pass
    fields = {k: getattr(exc, k) for k in ("index", "time", "joint", "reason", "value", "limit")
              if hasattr(exc, k)}
    return ("fields", type(exc).__name__, str(exc), fields)


class _Models:
    """The robot model and IK per robot configuration, built once in the server."""

    def __init__(self):
        self._built: dict[bytes, tuple] = {}

    def get(self, robot_cfg):
        from nurbs_interp_ros.robot.ik import PenIk
        from nurbs_interp_ros.robot.model import RobotModel
        key = pickle.dumps(robot_cfg)
        if key not in self._built:
            robot = RobotModel(robot_cfg.model)
            self._built[key] = (robot, PenIk(robot, robot_cfg.ik))
        return self._built[key]


def _warm_plan(models, robot_cfg, planner_cfg) -> dict | None:
    """Plan the packaged butterfly up to its first chunk and drop it, so that the process's first
    job does not pay the first plan's one-time costs (measured, the planning process's first chunk
    of the butterfly alone: 0.40 s cold against 0.22 s warm). The IK keeps no state between
    solves, and the job's caches are its own: the next job plans as without it. Returns None, or
    what went wrong: {"rejected": the reason} (the butterfly does not suit this robot's
    configuration: not a bug) or {"error": the traceback}. The server serves all the same; its
    first job is then slower."""
    from nurbs_interp_ros.config import load_document
    from nurbs_interp_ros.robot.job import REJECTIONS
    from nurbs_interp_ros.robot.stream_job import start_stream_job
    from nurbs_interp_ros.ros.tools import BUTTERFLY
    try:
        robot, ik = models.get(robot_cfg)
        start_stream_job(load_document(BUTTERFLY), planner_cfg, robot_cfg, robot=robot, ik=ik)
    except REJECTIONS as exc:
        return {"rejected": f"{type(exc).__name__}: {exc}"}
    except Exception:  # noqa: BLE001 - reported with "ready" and logged by the node
        return {"error": traceback.format_exc()}
    return None


def serve(conn, robot_cfg, warm_planner_cfg=None) -> None:
    """The planning server's main loop: ("job", n, ...) messages, one job at a time; anything
    addressed to a job no longer running is ignored. Ends when the node closes the pipe. With
    ``warm_planner_cfg`` (and ``robot_cfg``) it first plans a built-in job (_warm_plan); "ready"
    carries that warm-up's failure, if any."""
    models = _Models()
    try:
        problem = None
        if robot_cfg is not None:
            models.get(robot_cfg)
            if warm_planner_cfg is not None:
                problem = _warm_plan(models, robot_cfg, warm_planner_cfg)
        conn.send(("ready", problem))
        pending = None
        while True:
            msg = pending or conn.recv()
            pending = None
            if msg[0] == "job":
                pending = _run_job(conn, models, *msg[1:])
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        return                                       # the node went away


def _run_job(conn, models, n, doc, planner_cfg, robot_cfg, period: float, credit: int, feed_scale: float = 1.0):
    """Plan job ``n`` and send its chunks; returns a next job's message that arrived meanwhile."""
    from nurbs_interp_ros.robot.job import REJECTIONS
    from nurbs_interp_ros.robot.stream_job import start_stream_job
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        try:
            robot, ik = models.get(robot_cfg)
            job = start_stream_job(doc, planner_cfg, robot_cfg, period=period, robot=robot, ik=ik,
                                   feed_scale=feed_scale)
        except REJECTIONS as exc:
            conn.send((n, "rejected", _problem(exc)))
            return None
        took = {"first_chunk_s": round(time.perf_counter() - t0, 6),
                "first_chunk_cpu_s": round(time.process_time() - c0, 6)}
        conn.send((n, "first", _pack(job.first), job.horizon, took))
        job._remember(job.first)
        try:
            return _serve_chunks(conn, n, job, credit, ik)
        except REJECTIONS as exc:
            conn.send((n, "problem", _problem(exc)))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        raise
    except Exception:  # noqa: BLE001 - a bug: its traceback goes to the node; the server goes on
        conn.send((n, "error", traceback.format_exc()))
    return None


class _Interrupted(Exception):
    """A message that ends the stream's current work (a re-timing, a stop, the next job)."""


class _Inbox:
    """Reads the node's messages during the IK (JointStream.interrupt): credit is counted at once,
    anything else is kept for the loop and interrupts the work in progress."""

    def __init__(self, conn, n: int, credit: int):
        self.conn, self.n, self.credit, self.kept = conn, n, credit, None
        self.released: set[int] = set()              # prepared resumes the node let go on

    def __call__(self) -> None:
        while self.kept is None and self.conn.poll():
            msg = self.conn.recv()
            if msg[0] != "job" and msg[1] != self.n:
                continue                             # for a job that has ended
            if msg[0] == "credit":
                self.credit += msg[2]
                continue
            if msg[0] == "release":
                self.released.add(msg[2])
                continue
            self.kept = msg
        if self.kept is not None:
            raise _Interrupted()

    def next(self):
        msg, self.kept = (self.kept, None) if self.kept is not None else (self.conn.recv(), None)
        return msg


def _serve_chunks(conn, n, job, credit: int, ik):
    """Send the job's chunks as the node takes them; re-time it when asked (feed override, hold,
    resume: ("retime", n, index, feed_scale, gen, state, before, sent_monotonic, prepared); a hold
    the node makes itself: ("pause", n, gen)); while held, wait for the resume. A prepared resume
    (planned while the node holds) stops after its first chunk until ("release", n, gen); one
    that cannot be planned leaves the job paused. A re-timing,
    stop or next job arriving during the IK of a chunk interrupts it at once (_Inbox); if it then
    does not re-time the job (a refused re-timing), the plan continues from the last setpoint
    handed on, at the same feed scale and generation."""
    inbox = _Inbox(conn, n, credit)
    from nurbs_interp_ros.core.plan import PlanningError
    from nurbs_interp_ros.core.scurve import InfeasibleProfile
    chunk, done_sent, broken, asked, timing = None, False, False, None, None
    gate = None                                      # a prepared resume's gen, waiting for release
    while True:
        if gate is not None and gate in inbox.released:
            gate = None
        if chunk is None and inbox.kept is None and gate is None:
            if broken:                               # interrupted by what did not re-time it:
                if not job.held:                     # continue as it was (held or paused: stay so)
                    job.continue_at(job.feed_scale, ik)
                broken = False
            job.stream.interrupt = inbox
            try:
                chunk = _next_capped(conn, n, job, ik)
            except _Interrupted:
                chunk, broken = None, True           # the stream's generator is gone
            except (PlanningError, InfeasibleProfile, ValueError) as exc:
                if asked is None:
                    raise
                # the re-timing asked for could not be planned: refused, the plan goes on as it was
                # (a ValueError is a bug of the re-timing: its traceback goes with the refusal)
                job.undo_retime()
                if asked[2]:                         # a prepared resume: the job stays paused
                    job.pause(job.gen)
                conn.send((n, "retime_refused", {
                    "gen": asked[1], "index": asked[0], "reason": f"{type(exc).__name__}: {exc}",
                    **({"traceback": traceback.format_exc()} if isinstance(exc, ValueError) else {})}))
                chunk, broken, asked = None, True, None
                continue
            finally:
                job.stream.interrupt = None
            if chunk is not None and asked is not None:   # the re-timing's first chunk is planned
                gate = asked[1] if asked[2] else None  # (a prepared one waits after it)
                asked = None
            if chunk is None and not broken and not job.held and not done_sent:
                conn.send((n, "done", job.done_status()))   # a re-timing may still come: wait
                done_sent = True
            if chunk is not None and chunk.gen != job.gen:
                chunk = None                         # planned before the latest re-timing
                continue
        if chunk is None or inbox.credit <= 0 or inbox.kept is not None or conn.poll():
            msg = inbox.next()                       # blocks while held or out of credit
            if msg[0] == "job":
                return msg                           # the node moved on without a stop
            if msg[1] != n:
                continue                             # for a job that has ended
            if msg[0] == "stop":
                conn.send((n, "stopped"))
                return None
            if msg[0] == "credit":
                inbox.credit += msg[2]
            elif msg[0] == "release":
                inbox.released.add(msg[2])
            elif msg[0] == "pause":                  # the node holds the job itself: plan no more
                job.pause(msg[2])
                chunk, broken, asked, timing, gate = None, False, None, None, None
            elif msg[0] == "retime":
                _, _, i, scale, gen, state, before, t_sent, prepared = msg
                t0 = time.perf_counter()
                # where a re-timing's time goes, monotonic clock (one per machine) [s]: sent by
                # the node, read here, planned (core), first chunk out (IK + checks + release)
                timing = {"gen": gen, "sent": t_sent, "read": time.monotonic()}
                try:
                    info = job.retime(i, min(float(scale), job.cap), gen, state, before, ik=ik,
                                      prepared=prepared)
                except ValueError as exc:
                    conn.send((n, "retime_refused", {"gen": gen, "index": i, "reason": str(exc)}))
                    continue
                chunk, done_sent, broken, asked, gate = None, False, False, (i, gen, prepared), None
                info.update(requested=float(scale), plan_s=round(time.perf_counter() - t0, 6))
                timing["planned"] = time.monotonic()
                conn.send((n, "retimed", info))
            continue
        first_of_retime = timing is not None and chunk.gen == timing["gen"]
        if first_of_retime:
            timing["out"] = time.monotonic()
        conn.send((n, "chunk", _pack(chunk, timing if first_of_retime else None)))
        if first_of_retime:
            timing = None
        inbox.credit -= 1
        chunk = None


def _next_capped(conn, n, job, ik):
    """The job's next chunk; a joint velocity or acceleration problem found ahead while the
    feed scale is above 1 lowers the scale (re-timed from the last setpoint handed on, the same
    generation: the node sees a continuation) instead of failing the job, down to 1."""
    from nurbs_interp_ros.robot.ik import PlanRejected
    while True:
        try:
            return job.next_chunk()
        except PlanRejected as exc:
            joint_rate = "velocity" in exc.reason or "acceleration" in exc.reason
            if not joint_rate or job.feed_scale <= 1.0:
                raise
            scale = max(1.0, job.feed_scale * CAP_STEP)
            job.cap = scale
            info = job.continue_at(scale, ik)
            info.update(reason=f"{exc.reason} ({exc.joint}, {exc.value:.4g} > {exc.limit:.4g}) at setpoint {exc.index}")
            conn.send((n, "capped", info))


# The feed scale is lowered by this factor per joint velocity / acceleration problem found ahead.
CAP_STEP = 0.9
