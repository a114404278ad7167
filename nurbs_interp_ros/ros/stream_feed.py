"""The curve of a windowed job (robot.stream_job.StreamJob) as a setpoint source of the streamer.

:class:`ChunkFeed` has a thread that takes the job's joint chunks as the plan and its check
produce them (each checked a path stop's horizon ahead) and keeps at most ``max_ahead`` setpoints
of them; ``get(k)`` hands setpoint k to the streamer as ``(q, qd, pen, feed row)`` like
ros.setpoints.ArraySeq (qd by central differences, 0 at both ends; feed row u, s [m], v, a, j
SI). A problem found ahead is kept in ``problem`` (robot.job.REJECTIONS: the job fails with a
stop along the path before it), anything else in ``error`` (a bug); ``local_table``: u(s) ahead,
for that stop. A feed hold made in the node (ros.stream_hold) puts its own rows in (peek ...).
"""
from __future__ import annotations

import collections
import threading
import time

import numpy as np

from .renumber import shifted, shifted_problem
from .stream_node_rows import NodeRows
from .stream_resume import HeldResume

__all__ = ["ChunkFeed"]


class ChunkFeed(NodeRows, HeldResume):
    """See the module docstring; ``start``: the stream index of the curve's first setpoint."""

    # Re-timing latencies [s] (request -> first re-timed chunk here) per kind, no faster than the
    # running plan, faster, or a resume, as seen by the feeds of this process (its jobs one by one); until
    # seen, about what they took on this 2-core machine with the nodes running (bench section 9).
    latency_s = {"slower": 0.03, "faster": 0.03, "resume": 0.02}

    def __init__(self, job, start: int, max_ahead: int = 2000, wait_s: float = 0.5):
        self.job, self.start, self.max_ahead, self.wait_s = job, int(start), int(max_ahead), wait_s
        self._cv = threading.Condition()
        self._rows: collections.deque = collections.deque()     # (k0, q, qd, pen, feed)
        self._ready = 0           # curve setpoints with their row ready
        self._read = -1           # the latest curve setpoint the streamer asked for
        self._tail = None         # the latest chunk's last row, waiting for its successor's first q
        self._q_before = None     # the last setpoint of the latest chunk
        self._gen = 0             # the plan's generation streamed (one more per re-timing)
        self._gen_asked = 0       # the latest generation asked for
        self._pending = None      # the re-timing asked for, until its first chunk is spliced in
        self._deferred = None     # a re-timing waiting for rows as far ahead as its lead (below)
        self.spliced: dict[int, int] = {}   # generation -> its first curve setpoint index
        self.offsets: dict[int, int] = {}   # generation -> numbered this much later (_late_resume)
        self.prepared_gens: set[int] = set()  # generations of resumes prepared while held
        self.bridge_asks: set[int] = set()    # generations asked for by an override's bridge (ask_after)
        self.retries = 0          # re-timings asked for again because the first came too late
        # the latest asks (gen, curve setpoint, setpoints ahead of the streamer, monotonic time):
        # what a bridge that ended at rest asked for (FeedControl reports them)
        self.asks: collections.deque = collections.deque(maxlen=8)
        # per re-timing spliced in: where its time went [s] from the ask (planning process: in
        # the pipe, core plan, first chunk's IK + checks; back through the pipe to the splice)
        self.retime_timings: list[dict] = []
        self.scale_streamed = float(getattr(job, "feed_scale", 1.0))   # the feed scale streamed
        if hasattr(job, "refused_hook"):
            job.refused_hook = self._retime_refused
        self.held = False         # the plan ended at rest on the path (a feed hold): rows repeat
        self.held_row = None      # (q, pen, feed row) of the held setpoint
        self.held_index = None    # its curve setpoint index (where the stop came to rest)
        self.announced = False    # the streamer reported the hold ('held')
        self.done = False
        self.problem = None
        self.error = None
        self._closed = False
        self._thread = threading.Thread(target=self._produce, name="chunk_feed", daemon=True)
        self._thread.start()

    # -- producer --------------------------------------------------------------------------------------
    def _rows_of(self, chunk):
        """Rows of ``chunk`` but its last (which waits for its successor's first q), and that
        last row's pending data. qd by central differences; 0 at the curve's start."""
        q = chunk.q
        n = len(q)
        sm, sc = chunk.samples, self.job.scale
        feed = np.column_stack([sm.u, sm.s * sc, sm.v * sc, sm.a * sc, sm.j * sc])
        before = q[:1] if self._q_before is None else self._q_before[None, :]
        qp = np.vstack([before, q])                       # setpoint i of the chunk is qp[i + 1]
        qd = (qp[2:] - qp[:-2]) / (2.0 * self.job.period)   # rows 0 .. n-2
        if self._q_before is None and n > 1:
            qd[0] = 0.0
        tail = (chunk.k0 + n - 1, q[-1], qp[-2], chunk.targets[-1], feed[-1], self._q_before is None and n == 1)
        self._q_before = q[-1].copy()
        return (chunk.k0, q[:-1], qd, chunk.targets[:-1], feed[:-1]), tail

    def _tail_row(self, tail, q_next):
        """The held-back last row of a chunk once the next setpoint (None: at rest after it) is known."""
        k, q, q_prev, pen, feed, first = tail
        qd = np.zeros_like(q) if (q_next is None or first) else (q_next - q_prev) / (2.0 * self.job.period)
        return k, q[None, :], qd[None, :], pen[None, :], feed[None, :]

    def _push(self, rows, gen: int) -> bool:
        ask = None
        with self._cv:
            # at most max_ahead rows ahead of the streamer - unless a re-timing is pending: its
            # reply and first chunk come through the pipe behind the chunks sent before it, so
            # those are taken at once (the rows after the re-timed setpoint go at the splice)
            while (self._ready - self._read > self.max_ahead and not self._closed and gen == self._gen
                   and self._pending is None):
                self._cv.wait(self.wait_s)
            if self._closed:
                return False
            if gen != self._gen:                 # re-timed meanwhile: these rows are stale
                return True
            if len(rows[1]):
                self._rows.append(rows)
                self._ready += len(rows[1])
            ask = self._deferred_due()
            self._cv.notify_all()
        if ask is not None:
            self.job.retime(*ask)
        return True

    def _deferred_due(self):
        """(under the lock) The deferred re-timing's ask once the rows reach its lead, else None."""
        d = self._deferred
        if d is None or self._read + d["lead"] > self._ready - 1:
            return None
        self._deferred = None
        return self._ask(self._read + d["lead"], d["scale"], d["lead"], d["gen"])

    def _produce(self) -> None:
        from nurbs_interp_ros.robot.job import REJECTIONS

        from .realtime import set_normal_scheduling
        set_normal_scheduling()            # planning ahead is not the streamer's real-time work
        try:
            for chunk in self.job.chunks(until_done=False):
                gen = getattr(chunk, "gen", 0)
                ask, out = None, None
                with self._cv:                   # rows and the tail of the current generation only
                    if self._pending is not None and gen == self._pending["gen"]:
                        if not self._wait_prepared(self._pending):
                            continue                        # a prepared resume superseded
                        t_in, prepared = time.monotonic(), "prepared" in self._pending
                        chunk = self._late_resume(chunk)
                        ask = self._splice(chunk)           # the re-timing asked for: in, or again
                        if ask is None and not prepared and gen == self._gen:   # (a prepared one: asked long before)
                            self._timed(getattr(chunk, "timing", None), t_in, gen)
                    elif self.offsets.get(gen):
                        chunk = shifted(chunk, self.offsets[gen])
                    if gen == self._gen:                    # (else planned before a re-timing, or late)
                        out = [] if self._tail is None else [self._tail_row(self._tail, chunk.q[0])]
                        rows, self._tail = self._rows_of(chunk)
                        out.append(rows)
                        if chunk.last:
                            out.append(self._tail_row(self._tail, None))
                if ask is not None:
                    self.job.retime(*ask)
                if out is None:
                    continue
                for rows in out:
                    if not self._push(rows, gen):
                        return
                if chunk.last:
                    with self._cv:
                        if gen == self._gen:
                            self._tail = None
                            self._end_of_gen(chunk)
                            self._cv.notify_all()
            with self._cv:                      # the job ended (closed): nothing more comes
                self.done = self.done or not self.held
                self._cv.notify_all()
        except REJECTIONS as exc:
            with self._cv:
                self.problem = shifted_problem(exc, self.offsets.get(self._gen, 0))
                self._cv.notify_all()
        except Exception as exc:  # noqa: BLE001 - a bug: the streamer fails the job with it
            with self._cv:
                self.error = exc
                self._cv.notify_all()

    def _end_of_gen(self, chunk) -> None:
        """The last chunk of the plan so far: the curve's end (``done``; a re-timing may still
        re-open it), or the end of a hold's stop (``held``)."""
        if getattr(chunk, "held", False):
            self._set_held()
        else:
            self.done = True
            d, self._deferred = self._deferred, None
            listener = getattr(self.job, "listener", None)
            if d is not None and listener is not None:   # the rows never reached its lead
                listener("retime_refused", {"gen": d["gen"], "index": None, "reason": (
                    "the job ends before the change could apply (fewer setpoints left than it "
                    "takes to re-time)")})

    # -- streamer --------------------------------------------------------------------------------------
    def __len__(self) -> int:
        """The stream index after the last setpoint known so far (+1 while more may come; while
        held, always beyond the next one asked for: the held setpoint repeats)."""
        with self._cv:
            if self.held and not self.trouble:
                return self.start + max(self._ready, self._read + 1) + 1
            more = not (self.done or self.problem is not None or self.error is not None)
            return self.start + self._ready + (1 if more else 0)

    @property
    def trouble(self):
        """The problem found ahead (or the bug), None while all is well."""
        return self.problem or self.error

    def available(self, k: int) -> bool:
        with self._cv:
            return k - self.start < self._ready

    def get(self, k: int):
        """Setpoint k (waits while the producer is behind; IndexError if it never comes)."""
        i = k - self.start
        with self._cv:
            while i >= self._ready and not (self.done or self.held or self.problem or self.error or self._closed):
                self._cv.wait(self.wait_s)
            if i >= self._ready and self.held and not self.trouble:
                self._read = max(self._read, i)       # at rest on the path: the held setpoint
                q, pen, feed = self.held_row
                return q, np.zeros_like(q), pen, feed
            while self._rows and self._rows[0][0] + len(self._rows[0][1]) <= i:
                self._rows.popleft()            # behind the stream: dropped
            self._read = max(self._read, i)
            self._cv.notify_all()
            try:
                return self._row(i)
            except IndexError:
                pass
        raise IndexError(f"curve setpoint {i} is not available ({self.problem or self.error or 'ended'})")

    def retime(self, k: int, feed_scale: float):
        """Plan the rest again after stream index ``k`` (a setpoint not streamed yet, or for a
        held job any index: it waits there) with the new feed scale. The rows after k stay until
        the re-timed ones arrive; if the streamer has passed k by then, the re-timing is asked
        for again further ahead (by 1.5 x what it took, at least twice as far) within the rows it
        still has, so the stream does not wait for a slow re-timing - unless it runs out of
        rows: then it waits at the last one (the sim's jitter buffer covers such a pause). If k
        is beyond the rows there are, the re-timing waits until the rows reach that far ahead of
        the stream (once asked, the planning process plans no more of the running plan's rows).
        Returns the curve setpoint index re-timed after (asked for), or None (nothing sent)."""
        i = k - self.start
        with self._cv:
            if self.trouble or self._closed:
                return None                            # (a pending re-timing is superseded)
            self._deferred = None                      # (a deferred one is superseded too)
            if (r := self._release_prepared(float(feed_scale))) is not None:
                return r                               # the resume prepared while held: at once
            if self.held and self._read >= self._ready - 1:
                i = max(i, self._read + 1)             # at rest: any setpoint ahead will do
            if i <= self._read:
                return None
            elif self.done and not self.held:          # the plan is complete: within its rows
                i = min(i, self._ready - 1)
                if self._ready - i <= self.job.horizon.setpoints:
                    return None                        # the job ends within a stop's horizon
            elif i > self._ready - 1 and not self.held:    # (held: at rest beyond the rows)
                # fewer rows ahead than the lead: once the planning process switches to the
                # re-timing no more of these rows come, so asking now, at the last row, would
                # leave the stream waiting there; ask once the rows reach that far ahead
                self._gen_asked += 1
                self._deferred = {"gen": self._gen_asked, "scale": float(feed_scale),
                                  "lead": i - self._read}
                return i
            ask = self._ask(i, float(feed_scale), max(i - self._read, 1))
        self.job.retime(*ask)
        return i

    def _ask(self, i: int, scale: float, lead: int, gen: int | None = None) -> tuple:
        """(under the lock) The re-timing after row i: the next generation (or ``gen``, reserved
        by a deferred one), the state there."""
        if gen is None:
            self._gen_asked += 1
            gen = self._gen_asked
        if self.held and i >= self._ready:
            q, _, f = self.held_row
            before = (q, q)
            state = (float(f[0]), float(f[1]) / self.job.scale, 0.0, 0.0, 0.0)
        else:
            q_i, _, _, f = self._row(i)
            before = (self._row(i - 1)[0] if i > 0 else q_i, q_i)
            sc = self.job.scale
            state = (float(f[0]), float(f[1]) / sc, max(float(f[2]) / sc, 0.0), float(f[3]) / sc, float(f[4]) / sc)
        self._pending = {"gen": gen, "i": i, "scale": scale, "lead": lead, "tries": 1,
                         "t": time.monotonic(), "kind": self._kind(scale)}
        self.asks.append((gen, i, i - self._read, self._pending["t"]))
        self._cv.notify_all()                          # a producer waiting in _push goes on
        return i, scale, gen, state, before

    def _timed(self, timing: dict | None, t_in: float, gen: int) -> None:
        """(under the lock) The spliced re-timing's stages from its chunk's timing (monotonic
        stamps of the planning process, ros.stream_server) and this end's splice time ``t_in``."""
        if not timing:
            return
        self.retime_timings.append({"gen": gen,
            "to_server_ms": 1e3 * (timing["read"] - timing["sent"]),
            "plan_ms": 1e3 * (timing["planned"] - timing["read"]),
            "first_chunk_ms": 1e3 * (timing["out"] - timing["planned"]),
            "back_ms": 1e3 * (t_in - timing["out"]),
            "total_ms": 1e3 * (t_in - timing["sent"])})
        del self.retime_timings[:-100]

    def _retime_refused(self, info: dict) -> None:
        """The planning process refused the re-timing asked for: the plan goes on as it was."""
        with self._cv:
            if self._pending is not None and self._pending["gen"] == info.get("gen"):
                self._pending = None

    def _kind(self, scale: float) -> str:
        return "resume" if self.held else "faster" if scale > self.scale_streamed else "slower"

    def lead(self, scale: float, minimum: int) -> int:
        """Setpoints ahead of the stream to re-time after, for a change to ``scale``: ``minimum``,
        or more where re-timings of that kind were seen to take longer (1.3 x, at 1 per ms); for
        a job held at rest 2, whatever it takes (a late resume goes in late: _late_resume)."""
        with self._cv:
            at_rest = self.held and self._read >= self._ready - 1
        return 2 if at_rest else max(int(minimum), int(1.3e3 * self.latency_s[self._kind(scale)]) + 1)

    @property
    def asked_gen(self) -> int:
        """The generation of the latest re-timing asked for."""
        return self._gen_asked

    def _row(self, i: int):
        for k0, q, qd, pen, feed in self._rows:
            if k0 <= i < k0 + len(q):
                j = i - k0
                return q[j], qd[j], pen[j], feed[j]
        raise IndexError(i)

    def _splice(self, chunk):
        """(under the lock) The first chunk of the generation asked for: spliced in after row i if
        the streamer has not read past i; else None and the re-timing is asked for again."""
        p = self._pending
        i = p["i"]
        if self._read <= i:
            if self.held and i >= self._ready - 1:    # the held setpoint up to i, then the new plan
                q, pen, feed = self.held_row
                first = max(self._ready, self._read + 1)
                n = i - first + 1
                if n > 0:
                    self._rows.append((first, np.repeat(q[None, :], n, 0), np.zeros((n, q.size)),
                                       np.repeat(pen[None, :], n, 0), np.repeat(feed[None, :], n, 0)))
            else:                                      # (a resume during a hold's stop, too)
                self._drop_after(i)
            self.held, self.held_row, self.held_index = False, None, None
            self._ready = i + 1
            self.done = False
            self._q_before = self._rows[-1][1][-1].copy()
            self._tail = None
            self._gen, self.scale_streamed = p["gen"], p["scale"]
            self.spliced[p["gen"]] = i + 1
            self._pending = None
            seen, old = time.monotonic() - p["t"], self.latency_s[p["kind"]]
            if "prepared" not in p:                    # (a prepared one came long before)
                self.latency_s[p["kind"]] = seen if old is None else max(seen, 0.7 * old + 0.3 * seen)
            return None
        # too late: again, further ahead - 1.5 x what this one took (1 setpoint per ms), at least
        # twice as far; the next re-timings of this kind ask that far ahead too (lead)
        took = time.monotonic() - p["t"]
        if self.held and p["gen"] in self.bridge_asks:    # an override's bridge ended at rest: it holds
            self._pending = None                          # (feed_hold false resumes it, FeedControl)
            self.latency_s[p["kind"]] = max(self.latency_s[p["kind"]], took)
            return None
        lead = max(2 * p["lead"], int(1.5e3 * took) + 10)
        self.latency_s[p["kind"]] = max(self.latency_s[p["kind"]], took)
        j = self._read + lead         # (held: the held setpoint repeats up to there)
        if not self.held and j >= self._ready:   # the last row there is; at worst the streamer waits there
            j = max(self._read, self._ready - 1)
        tries = p["tries"] + 1
        ask = self._ask(j, p["scale"], lead)
        self._pending["tries"] = tries
        self.retries += 1
        return ask

    def last_available_u(self) -> float:
        """u of the last setpoint handed over by the check (the checked path reaches beyond it)."""
        with self._cv:
            return float(self._rows[-1][4][-1, 0]) if self._rows else 0.0

    def local_table(self, u0: float, s0: float):
        """u(s) over at least the path stop's horizon ahead of (u0, s0) [document units]."""
        du = max(self.last_available_u() - u0, 1e-6)
        from .stream_hold import LocalTable
        return LocalTable(self.job.curve, u0, s0, self.job.horizon.distance, du)

    def path_stop(self, ik, placement, k: int, feed_row, q, table=None):
        """The jerk-limited stop along the path from the last published setpoint (its feed row,
        None right after the approach: at rest at the curve's start), or None if it does not fit
        in ``table`` (u(s); default: ``local_table`` there)."""
        from .setpoints import PathStop
        sc = self.job.scale
        u0, s0, v0, a0 = (0.0, 0.0, 0.0, 0.0) if feed_row is None else (
            float(feed_row[0]), float(feed_row[1]) / sc, float(feed_row[2]) / sc, float(feed_row[3]) / sc)
        table = self.local_table(u0, s0) if table is None else table
        stop = PathStop(self.job, table, ik, placement, k, s0, v0, a0, q)
        return stop if stop.fits() else None

    def close(self) -> None:
        """End the producer (and a job planned in a process of its own)."""
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        getattr(self.job, "close", lambda: None)()
        self._thread.join(timeout=5.0)
