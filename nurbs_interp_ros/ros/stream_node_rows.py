"""The rows of a windowed job's ChunkFeed made by the node itself (a mixin of
ros.stream_feed.ChunkFeed): a feed hold's stop (ros.stream_hold) and an override's bridge
(ros.stream_bridge) take over from a curve setpoint a few ahead of the streamer (:meth:`peek`,
:meth:`take_over`) and hand their rows on batch by batch (:meth:`append_rows`); a bridge then
has the planning process re-time from one of its own setpoints (:meth:`ask_after`).
"""
from __future__ import annotations

import time

__all__ = ["NodeRows"]


class NodeRows:
    """Mixin of ros.stream_feed.ChunkFeed (its lock ``_cv``, rows, generations)."""

    @property
    def streamed_gen(self) -> int:
        """The generation of the plan (or the node's rows) being streamed."""
        return self._gen

    def peek(self, lead: int):
        """For a stop after curve setpoint i - 1, ``lead`` ahead of the last one read: (i, generation,
        (q, feed row) of i - 1, q of i - 2, the rows ahead [(k0, feed rows, q)]); None if held, in
        trouble, the rows end before i, or the complete plan within a stop's horizon of it."""
        with self._cv:
            i = self._read + 1 + max(int(lead), 1)
            if (self.trouble or self._closed or self.held or i > self._ready
                    or (self.done and self._ready - i <= self.job.horizon.setpoints)):
                return None
            q1, _, _, f1 = self._row(i - 1)
            return (i, self._gen, (q1.copy(), f1.copy()), self._row(i - 2)[0].copy(),
                    [(r[0], r[4], r[1]) for r in self._rows])

    def take_over(self, i: int, gen_seen: int, scale: float | None = None) -> int | None:
        """From curve setpoint i on, the node's own rows (:meth:`append_rows`): the rows after i - 1,
        the planning process's chunks from now on (a generation of the node's, returned) and a
        re-timing asked for go; ``scale``: the feed scale the node's rows stream at (None: as
        before). None if i was read or the plan changed since :meth:`peek`."""
        with self._cv:
            if self.trouble or self._closed or self.held or i <= self._read + 2 or self._gen != gen_seen:
                return None                            # (+ 2: time for the stop's first batch)
            self._drop_after(i - 1)
            self._ready = i
            self._gen_asked += 1
            self._gen = self._gen_asked
            self.spliced[self._gen] = i
            self._pending = self._deferred = self._tail = None
            self.done = False
            if scale is not None:                      # (an override's bridge: its feed scale)
                self.scale_streamed = float(scale)
            self._cv.notify_all()
            return self._gen

    def append_rows(self, rows, held: bool = False, gen: int | None = None) -> bool:
        """The node's own rows (k0, q, qd, pen, feed) after the last (or None); ``held``: at rest
        there. With ``gen``: only while that generation of the node's is streamed (False once a
        re-timing replaced it: the rows go)."""
        with self._cv:
            if gen is not None and (self._gen != gen or self._closed):
                return False
            if rows is not None and len(rows[1]):
                self._rows.append(rows)
                self._ready += len(rows[1])
            if held:
                self._set_held()
            ask = self._deferred_due()         # a re-timing waiting for rows that far ahead (retime)
            self._cv.notify_all()
        if ask is not None:
            self.job.retime(*ask)
        return True

    def ask_after(self, i: int, scale: float, gen: int) -> int | None:
        """The planning process re-times the node's generation ``gen`` after its curve setpoint
        i (handed on already: the state and joints there are the node's) at ``scale``: its first
        chunk goes in after i (ChunkFeed._splice, asked again further ahead if late). None if
        the streamer read i, ``gen`` is no longer streamed, or a re-timing was asked for since
        the take-over (it goes on: this one would undo it)."""
        with self._cv:
            if (self._gen != gen or self._gen_asked != gen or self._deferred is not None or self.trouble
                    or self._closed or i <= self._read or i >= self._ready):
                return None
            ask = self._ask(i, float(scale), i - self._read)
            self.bridge_asks.add(ask[2])
        self.job.retime(*ask)
        return i

    def wait_rows(self, n: int, timeout: float = 1.0) -> bool:
        """Wait until the feed has n curve setpoints' rows (or has ended, or ``timeout``)."""
        deadline = time.monotonic() + timeout
        with self._cv:
            while (self._ready < n and not (self.done or self.trouble or self._closed)
                   and time.monotonic() < deadline):
                self._cv.wait(0.05)
            return self._ready >= n

    def wait_room(self, gen: int, ahead: int, timeout: float = 1.0) -> bool:
        """Wait while the node's generation ``gen`` has ``ahead`` or more rows ahead of the
        streamer; False once it is replaced (or the feed closed or in trouble)."""
        deadline = time.monotonic() + timeout
        with self._cv:
            while (self._gen == gen and not (self.trouble or self._closed)
                   and self._ready - self._read > ahead and time.monotonic() < deadline):
                self._cv.wait(0.05)
            return self._gen == gen and not (self.trouble or self._closed)

    def fail(self, exc: Exception, gen: int | None = None) -> None:
        """A problem (robot.job.REJECTIONS) or a bug in making the node's own rows: the job stops
        (with ``gen``: only while that generation of the node's is streamed - rows that were
        replaced never stream)."""
        from nurbs_interp_ros.robot.job import REJECTIONS
        with self._cv:
            if gen is not None and self._gen != gen:
                return
            self.problem, self.error = (exc, self.error) if isinstance(exc, REJECTIONS) else (self.problem, exc)
            self._cv.notify_all()

    def _set_held(self) -> None:
        """(under the lock) At rest at the last row: the job holds there."""
        self.held, self.held_index, self.announced = True, self._ready - 1, False
        self.held_row = self._rows[-1][1][-1], self._rows[-1][3][-1], self._rows[-1][4][-1]

    def _drop_after(self, i: int) -> None:
        """(under the lock) The rows after curve setpoint i go."""
        while self._rows and self._rows[-1][0] > i:
            self._rows.pop()
        if self._rows:
            k0, q, qd, pen, feed = self._rows[-1]
            m = i - k0 + 1
            self._rows[-1] = (k0, q[:m], qd[:m], pen[:m], feed[:m])
