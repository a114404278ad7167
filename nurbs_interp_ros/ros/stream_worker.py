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
import threading
import time
from types import SimpleNamespace

from .stream_server import serve

__all__ = ["PlanningServer", "RemoteStreamJob", "warm_up"]

PRELOAD = ["numpy", "pinocchio", "nurbs_interp_ros.robot.stream_job", "nurbs_interp_ros.core.lookahead",
           "nurbs_interp_ros.core.retime",
           "nurbs_interp_ros.ros.stream_server"]
_CONTEXT = None


def _context():
    global _CONTEXT
    if _CONTEXT is None:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        _CONTEXT = ctx
    return _CONTEXT


class PlanningServer:
    """One planning process and its pipe (see the module docstring); ``busy`` while a job uses it."""

    def __init__(self, robot_cfg=None, timeout: float = 120.0, warm_planner_cfg=None):
        ctx = _context()
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=serve, args=(child, robot_cfg, warm_planner_cfg),
                                name="windowed_planner", daemon=True)
        self.proc.start()
        child.close()
        self.busy = False
        self._send_lock = threading.Lock()
        if not self.conn.poll(timeout):
            self.close()
            raise RuntimeError(f"windowed planner process: not ready within {timeout:g} s")
        msg = self.recv()
        if msg[0] != "ready":
            raise RuntimeError(f"windowed planner process: unexpected {msg[0]!r} at start")
        self.warm_up_problem = msg[1]      # what went wrong with the warm-up plan, or None

    def alive(self) -> bool:
        return self.proc.is_alive() and not self.conn.closed

    def recv(self):
        try:
            return self.conn.recv()
        except (EOFError, OSError):
            code = self.proc.exitcode
            raise RuntimeError(f"windowed planner process ended unexpectedly (exit code {code})") from None

    def send(self, msg) -> bool:
        """Send (thread-safe: the feed's thread sends credit while the node asks for re-timings)."""
        try:
            with self._send_lock:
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


def warm_up(robot_cfg=None, planner_cfg=None, log=None) -> PlanningServer | None:
    """Start a planning server now (imports done, ``robot_cfg``'s model built and, with
    ``planner_cfg``, a built-in job planned to its first chunk: stream_server._warm_plan), so the
    first job does not wait; None if it could not be started (a job then tries again, and fails
    with the reason). The server's ``warm_up_problem`` says why a warm-up plan failed
    ({"error": traceback} or {"rejected": reason}); ``log`` (a node's logger) gets an error as an
    error, a rejection and a failed start as warnings."""
    try:
        server = PlanningServer(robot_cfg, warm_planner_cfg=planner_cfg)
    except (OSError, RuntimeError) as exc:
        if log is not None:
            log.warning(f"windowed planner: its process could not be started ahead ({exc}); "
                        "the first job starts it")
        return None
    with _LOCK:
        _SERVERS.append(server)
    problem = server.warm_up_problem or {}
    if log is not None and "error" in problem:
        log.error("windowed planner: the warm-up plan failed (a bug; the first job will be "
                  f"slower):\n{problem['error']}")
    elif log is not None and "rejected" in problem:
        log.warning("windowed planner: the built-in warm-up curve does not suit this robot "
                    f"configuration ({problem['rejected']}); the first job will be slower")
    return server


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
        self.refused_hook = None        # ros.stream_feed: a refused re-timing (the plan goes on)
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
                      gen=d.get("gen", 0), held=d.get("held", False), timing=d.get("timing"))

    def _recv(self):
        """The next message of this job (those of an earlier job are dropped); a message that
        ends the job marks it ended. Under the read lock: the feed's thread and close() read."""
        with self._read_lock:
            if self._ended:
                return ("stopped",)
            while True:
                msg = self._server.recv()
                if msg[0] == self.number:
                    if msg[1] in ("problem", "error", "rejected", "stopped"):
                        self._ended = True
                    return msg[1:]

    @property
    def plan(self):
        return self

    def chunks(self, until_done: bool = True):
        """The job's chunks; ``until_done`` False: go on after the plan is complete (a re-timing
        may re-open it) until the job is closed, as ros.stream_feed reads them."""
        yield self.first
        while True:
            msg = self._recv()
            if msg[0] == "chunk":
                self._server.send(("credit", self.number, 1))
                yield self._chunk(msg[1])
            elif msg[0] == "done":           # the plan is complete (a re-timing may re-open it)
                self._done_status = msg[1]
                if until_done:
                    return
            elif msg[0] == "stopped":
                return
            elif msg[0] in ("retimed", "retime_refused", "capped"):
                if msg[0] == "retime_refused" and self.refused_hook is not None:
                    self.refused_hook(msg[1])
                if self.listener is not None:
                    self.listener(msg[0], msg[1])
            elif msg[0] == "problem":
                _raise(msg[1])
            else:
                raise RuntimeError(f"windowed planner process failed:\n{msg[1]}")

    def retime(self, i: int, feed_scale: float, gen: int, state: tuple, before: tuple,
               prepared: bool = False) -> None:
        """Ask the planning process to plan the rest again after curve setpoint ``i`` from
        ``state`` (u, s, v, a, j) with the joints ``before`` (at i - 1 and i), see
        robot.stream_job.StreamJob.retime; its chunks carry ``gen``. ``prepared``: a resume
        planned while held - the process plans its first chunk and waits for :meth:`release`."""
        self._server.send(("retime", self.number, int(i), float(feed_scale), int(gen), tuple(state),
                           tuple(before), time.monotonic(), bool(prepared)))

    def release(self, gen: int) -> None:
        """The prepared resume ``gen`` goes on: the planning process plans the rest of it."""
        self._server.send(("release", self.number, int(gen)))

    def pause(self, gen: int) -> None:
        """Tell the planning process the node holds the job itself (robot.stream_job.StreamJob.pause)."""
        self._server.send(("pause", self.number, int(gen)))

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
