"""The resume of a held windowed job (ros.stream_feed.ChunkFeed, whose mixin this is).

Held at rest, every held setpoint is the same, so a resume may go in after whichever setpoint
the streamer has read when its first chunk comes: :meth:`HeldResume._late_resume` numbers such a
late one that much later (and its generation's later chunks, ``ChunkFeed.offsets``) instead of
asking again. And it can be planned before it is asked for: :meth:`HeldResume.prepare_resume`
(FeedControl calls it once a hold the node made is complete, and again when the override changes
while held) asks the planning process for the resume from the held rest state at once; the
feed's producer keeps its first chunk back (the planning process plans at most its credit ahead
meanwhile) until a resume at that feed scale comes (ChunkFeed.retime releases it: it goes in
after the setpoint read, without a round trip) or a re-timing supersedes it.
"""
from __future__ import annotations

import time

from .renumber import shifted

__all__ = ["HeldResume"]


class HeldResume:
    """Mixin of ros.stream_feed.ChunkFeed (its lock ``_cv``, ``_pending``, rows and ``held``)."""

    def prepare_resume(self, scale: float) -> int | None:
        """Ask for the resume from the held rest state at ``scale`` now; its chunks wait until a
        resume at that scale (or are dropped when another re-timing supersedes them). Returns the
        curve setpoint it is asked after, or None (not held, or the job in trouble)."""
        with self._cv:
            if not self.held or self.trouble or self._closed:
                return None
            p = self._pending
            if p is not None and p.get("prepared") and p["scale"] == float(scale):
                return p["i"]                          # prepared already at that scale
            ask = self._ask(self._ready, float(scale), 0)
            self._pending["prepared"] = True
            self.prepared_gens.add(ask[2])
        self.job.retime(*ask, prepared=True)
        return ask[0]

    def _release_prepared(self, scale: float) -> int | None:
        """(under the lock) Resume with the prepared plan if there is one at ``scale`` and the
        stream is at rest: the producer hands its first chunk on at once. Its index, or None."""
        p = self._pending
        if (p is None or not p.get("prepared") or p["scale"] != scale or not self.held
                or self._read < self._ready - 1):
            return None
        p["prepared"], p["t"] = False, time.monotonic()
        self._cv.notify_all()
        getattr(self.job, "release", lambda gen: None)(p["gen"])   # the process plans on
        return p["i"]

    def _wait_prepared(self, p: dict) -> bool:
        """(under the lock; the producer, with the first chunk of the re-timing ``p``) A prepared
        resume waits until it is released (True) or superseded or the feed closed (False)."""
        while self._pending is p and p.get("prepared") and not self._closed:
            self._cv.wait(0.5)
        return self._pending is p and not self._closed

    def _late_resume(self, chunk):
        """(under the lock) The re-timing's first chunk as it goes in: a resume at rest that came
        after the streamer passed its setpoint goes in after the one read (the held rows are all
        the same), numbered that much later, as its generation's later chunks (``offsets``)."""
        p = self._pending
        if not (self.held and p["i"] >= self._ready - 1 and self._read > p["i"]):
            return chunk
        d = self._read - p["i"]
        self.offsets[p["gen"]], p["i"] = d, self._read
        return shifted(chunk, d)

