"""A windowed job planned in a process of its own, beside the streamer.

The plan, the IK and the checks of a windowed job (robot.stream_job) run while the job streams;
in the node's process they would share the GIL with the 1 kHz streamer, and a planning thread
preempted while it holds the GIL stalls the stream (measured on two chained butterflies on this
shared 2-core machine: lateness p99 81-393 ms with a thread, against 9-40 ms planned whole).

The planning process is started once (:func:`warm_up`, multiprocessing "forkserver", with the
planning modules imported and the robot model built) and serves one job after another
(:class:`PlanningServer`): a job costs no process start, no imports and no model loading
(measured: 0.1-0.5 s of the time to the first setpoint when every job had a process of its own).
:class:`RemoteStreamJob` hands a job to an idle server (a new one if none is idle or one died)
and reads the chunks it sends; the server produces at most ``credit`` chunks ahead of what the
node has taken. Messages carry the job's number, so nothing of a stopped job reaches the next.
It offers what ros.stream_feed and the node use of a StreamJob: ``doc``, ``first``,
``horizon``, ``scale``, ``period``, ``curve`` (``plan.curve``), ``chunks()``,
``accepted_status()``, ``done_status()``, ``close()``. A problem found by the server is raised
again in the node as the same kind of exception (PlanRejected with its index, time, joint and
reason).
"""
from __future__ import annotations

import itertools
import multiprocessing as mp
import pickle
import threading
import time
import traceback
from types import SimpleNamespace

__all__ = ["PlanningServer", "RemoteStreamJob", "warm_up"]

PRELOAD = ["numpy", "pinocchio", "nurbs_interp_ros.robot.stream_job", "nurbs_interp_ros.core.lookahead"]
_CONTEXT = None


def _context():
    global _CONTEXT
    if _CONTEXT is None:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        _CONTEXT = ctx
    return _CONTEXT


# ---------------------------------------------------------------------------------- the server
def _pack(chunk) -> dict:
    sm = chunk.samples
    return {"k0": chunk.k0, "t": chunk.t, "q": chunk.q, "targets": chunk.targets, "last": chunk.last,
            "u": sm.u, "s": sm.s, "v": sm.v, "a": sm.a, "j": sm.j, "gen": chunk.gen, "held": chunk.held}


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


def _serve(conn, robot_cfg) -> None:
    """The planning server's main loop: ("job", n, ...) messages, one job at a time; anything
    addressed to a job no longer running is ignored. Ends when the node closes the pipe."""
    models = _Models()
    try:
        if robot_cfg is not None:
            models.get(robot_cfg)
        conn.send(("ready",))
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


def _serve_chunks(conn, n, job, credit: int, ik):
    """Send the job's chunks as the node takes them; re-time it when asked (feed override, hold,
    resume: ("retime", n, index, feed_scale, gen)); while held, wait for the resume."""
    chunk = None
    while True:
        if chunk is None:
            chunk = _next_capped(conn, n, job, ik)
            if chunk is None and not job.held:
                conn.send((n, "done", job.done_status()))
                return None
            if chunk is not None and chunk.gen != job.gen:
                chunk = None                         # planned before the latest re-timing
                continue
        if chunk is None or credit <= 0 or conn.poll():
            msg = conn.recv()                        # blocks while held or out of credit
            if msg[0] == "job":
                return msg                           # the node moved on without a stop
            if msg[1] != n:
                continue                             # for a job that has ended
            if msg[0] == "stop":
                conn.send((n, "stopped"))
                return None
            if msg[0] == "credit":
                credit += msg[2]
            elif msg[0] == "retime":
                _, _, i, scale, gen = msg
                t0 = time.perf_counter()
                try:
                    info = job.retime(i, min(float(scale), job.cap), gen, ik)
                except ValueError as exc:
                    conn.send((n, "retime_refused", {"gen": gen, "index": i, "reason": str(exc)}))
                    continue
                chunk = None
                info.update(requested=float(scale), plan_s=round(time.perf_counter() - t0, 6))
                conn.send((n, "retimed", info))
            continue
        conn.send((n, "chunk", _pack(chunk)))
        credit -= 1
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
            i = job.last_handed_on()
            job.cap = scale
            info = job.retime(i, scale, job.gen, ik)
            info.update(reason=f"{exc.reason} ({exc.joint}, {exc.value:.4g} > {exc.limit:.4g}) at setpoint {exc.index}")
            conn.send((n, "capped", info))


# The feed scale is lowered by this factor per joint velocity / acceleration problem found ahead.
CAP_STEP = 0.9


class PlanningServer:
    """One planning process and its pipe (see the module docstring); ``busy`` while a job uses it."""

    def __init__(self, robot_cfg=None, timeout: float = 120.0):
        ctx = _context()
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(child, robot_cfg), name="windowed_planner", daemon=True)
        self.proc.start()
        child.close()
        self.busy = False
        if not self.conn.poll(timeout):
            self.close()
            raise RuntimeError(f"windowed planner process: not ready within {timeout:g} s")
        msg = self.recv()
        if msg[0] != "ready":
            raise RuntimeError(f"windowed planner process: unexpected {msg[0]!r} at start")

    def alive(self) -> bool:
        return self.proc.is_alive() and not self.conn.closed

    def recv(self):
        try:
            return self.conn.recv()
        except (EOFError, OSError):
            code = self.proc.exitcode
            raise RuntimeError(f"windowed planner process ended unexpectedly (exit code {code})") from None

    def send(self, msg) -> bool:
        try:
            self.conn.send(msg)
            return True
        except (BrokenPipeError, OSError, EOFError):
            return False

    def close(self) -> None:
        self.conn.close()
        self.proc.join(timeout=2.0)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout=2.0)


_SERVERS: list[PlanningServer] = []
_LOCK = threading.Lock()
_NUMBERS = itertools.count(1)


def warm_up(robot_cfg=None) -> bool:
    """Start a planning server now (imports done, ``robot_cfg``'s model built), so the first job
    does not wait; False if it could not be started (a job then tries again, and fails with the
    reason)."""
    try:
        server = PlanningServer(robot_cfg)
    except (OSError, RuntimeError):
        return False
    with _LOCK:
        _SERVERS.append(server)
    return True


def _take_server(robot_cfg) -> PlanningServer:
    with _LOCK:
        for dead in [s for s in _SERVERS if not s.busy and not s.alive()]:
            _SERVERS.remove(dead)
            dead.close()
        for server in _SERVERS:
            if not server.busy:
                server.busy = True
                return server
    server = PlanningServer(robot_cfg)
    server.busy = True
    with _LOCK:
        _SERVERS.append(server)
    return server


def shut_down_servers() -> None:
    """Close every planning server (their processes end)."""
    with _LOCK:
        servers, _SERVERS[:] = list(_SERVERS), []
    for server in servers:
        server.close()


# ---------------------------------------------------------------------------------- the node
def _raise(problem) -> None:
    if problem[0] == "object":
        raise problem[1]
    _, name, text, fields = problem
    from nurbs_interp_ros.robot.ik import PlanRejected
    if name == "PlanRejected":
        raise PlanRejected(fields["index"], fields["time"], fields.get("joint"), fields["reason"],
                           fields.get("value", float("nan")), fields.get("limit", float("nan")),
                           text.split("; ", 1)[1] if "; " in text else "")
    raise RuntimeError(f"{name}: {text}")


class _Chunk(SimpleNamespace):
    def __len__(self) -> int:
        return int(self.t.size)


class RemoteStreamJob:
    """See the module docstring. Raises one of robot.job.REJECTIONS (or RuntimeError for a bug in
    the server) from the constructor when the start-up check refuses the job."""

    def __init__(self, doc, planner_cfg, robot_cfg, period: float, credit: int = 3, feed_scale: float = 1.0,
                 listener=None):
        from nurbs_interp_ros.core.plan import curve_from_document
        from nurbs_interp_ros.robot.model import pen_down_rotation
        self.doc, self.period, self.scale = doc, float(period), float(doc.length_scale_to_m)
        self.rotation = pen_down_rotation(robot_cfg.placement)
        self._done_status = None
        self._ended = False
        self.listener = listener        # called (kind, info) on "retimed", "retime_refused", "capped"
        self.feed_scale = float(feed_scale)   # the feed override it was planned with
        self._read_lock = threading.RLock()
        self._server = _take_server(robot_cfg)
        self.number = next(_NUMBERS)
        if not self._server.send(("job", self.number, doc, planner_cfg, robot_cfg, self.period, int(credit),
                                  float(feed_scale))):
            self.close()
            raise RuntimeError("windowed planner process: the job could not be sent (the process ended)")
        self.curve = curve_from_document(doc)        # while the server plans the first chunk
        try:
            msg = self._recv()
        except RuntimeError:
            self.close()
            raise
        if msg[0] == "rejected":
            self.close()
            _raise(msg[1])
        if msg[0] != "first":
            self._ended = True
            self.close()
            raise RuntimeError(f"windowed planner process: {msg[1] if len(msg) > 1 else msg[0]}")
        self.first, self.horizon, self.first_timing = self._chunk(msg[1]), msg[2], msg[3]

    @staticmethod
    def _chunk(d: dict) -> _Chunk:
        return _Chunk(k0=d["k0"], t=d["t"], q=d["q"], targets=d["targets"], last=d["last"],
                      samples=SimpleNamespace(u=d["u"], s=d["s"], v=d["v"], a=d["a"], j=d["j"]),
                      gen=d.get("gen", 0), held=d.get("held", False))

    def _recv(self):
        """The next message of this job (those of an earlier job are dropped); a message that
        ends the job marks it ended. Under the read lock: the feed's thread and close() read."""
        with self._read_lock:
            if self._ended:
                return ("stopped",)
            while True:
                msg = self._server.recv()
                if msg[0] == self.number:
                    if msg[1] in ("done", "problem", "error", "rejected", "stopped"):
                        self._ended = True
                    return msg[1:]

    @property
    def plan(self):
        return self

    def chunks(self):
        yield self.first
        while True:
            msg = self._recv()
            if msg[0] == "chunk":
                self._server.send(("credit", self.number, 1))
                yield self._chunk(msg[1])
            elif msg[0] == "done":
                self._done_status = msg[1]
                return
            elif msg[0] == "stopped":
                return
            elif msg[0] in ("retimed", "retime_refused", "capped"):
                if self.listener is not None:
                    self.listener(msg[0], msg[1])
            elif msg[0] == "problem":
                _raise(msg[1])
            else:
                raise RuntimeError(f"windowed planner process failed:\n{msg[1]}")

    def retime(self, i: int, feed_scale: float, gen: int) -> None:
        """Ask the planning process to plan the rest again after curve setpoint ``i`` (see
        robot.stream_job.StreamJob.retime); its chunks carry ``gen``."""
        self._server.send(("retime", self.number, int(i), float(feed_scale), int(gen)))

    def accepted_status(self) -> dict:
        return {"windowed": True, "horizon_setpoints": self.horizon.setpoints,
                "horizon_length": self.horizon.distance * self.scale, "units": "m, s", "process": True,
                **self.first_timing}

    def done_status(self) -> dict:
        return dict(self._done_status or {"windowed": True})

    def close(self, timeout: float = 5.0) -> None:
        """Stop the job; once the server has confirmed it (its messages up to then are read
        here or by the feed's thread) the server is free for the next job. A server that does
        not confirm within ``timeout`` is ended. Idempotent."""
        server = getattr(self, "_server", None)
        if server is None or getattr(self, "_closing", False):
            return
        self._closing = True
        if not self._ended:
            server.send(("stop", self.number))
        end = time.monotonic() + timeout
        while not self._ended and time.monotonic() < end:
            with self._read_lock:
                if not self._ended and server.conn.poll(0.05):
                    try:
                        self._recv()
                    except RuntimeError:         # the process ended: nothing more comes
                        self._ended = True
        if not self._ended:
            with _LOCK:
                if server in _SERVERS:
                    _SERVERS.remove(server)
            server.close()
        server.busy = False
