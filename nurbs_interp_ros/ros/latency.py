"""Where a job's time to its first setpoint goes: perf_counter stamps per job from the curve
message's arrival (``received``: its callback) to ``started`` (the first setpoint follows at
once), reported in the 'started' status as seconds since the arrival."""
from __future__ import annotations

import threading
import time

__all__ = ["StartLatency"]


class StartLatency:
    """Stamps per job id; a job's stamps go when it starts or is dropped (bounded by the queue)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._marks: dict[str, dict[str, float]] = {}

    def mark(self, job_id: str, step: str, at: float | None = None) -> None:
        with self._lock:
            self._marks.setdefault(job_id, {})[step] = time.perf_counter() if at is None else at

    def drop(self, job_id: str) -> None:
        with self._lock:
            self._marks.pop(job_id, None)

    def started(self, job_id: str) -> dict[str, float]:
        """Seconds from ``received`` to each step and to now (``started``); {} if not received."""
        now = time.perf_counter()
        with self._lock:
            marks = self._marks.pop(job_id, {})
        t_rx = marks.pop("received", None)
        if t_rx is None:
            return {}
        marks["started"] = now
        return {k: round(v - t_rx, 6) for k, v in marks.items()}
