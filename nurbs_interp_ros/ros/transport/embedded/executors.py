"""rclpy.executors subset: a single-threaded executor over the context's waitset."""
from __future__ import annotations

import ctypes as _ct
import time as _time
from typing import Any

_ATTACH = _ct.c_void_p          # dds_attach_t


class ExternalShutdownException(Exception):
    """The context was shut down (rclpy.shutdown, SIGTERM) while spinning."""


class Executor:
    """Runs the timers and subscription callbacks of its nodes in the calling thread."""

    _SLICE_NS = 100_000_000   # wait in slices so KeyboardInterrupt/SIGTERM stay responsive

    def __init__(self, *, context=None):
        from . import get_default_context
        self._context = context or get_default_context()
        self._nodes: list[Any] = []
        self._is_shutdown = False

    @property
    def context(self):
        return self._context

    def add_node(self, node: Any) -> bool:
        if node in self._nodes:
            return False
        self._nodes.append(node)
        return True

    def remove_node(self, node: Any) -> None:
        if node in self._nodes:
            self._nodes.remove(node)

    def get_nodes(self) -> list[Any]:
        return list(self._nodes)

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        self._is_shutdown = True
        return True

    def _entities(self) -> list[Any]:
        return [e for node in list(self._nodes)
                for e in (*node.subscriptions, *node.services, *node.clients)]

    def _run_timers(self) -> bool:
        ran = False
        for node in list(self._nodes):
            for timer in list(node.timers):
                if timer.is_ready():
                    timer._fire()
                    ran = True
        return ran

    def _dispatch(self, triggered: set[int] | None) -> bool:
        """Take and run the samples of the entities whose read condition triggered (ids, as
        :meth:`_wait` returns them; None: every entity)."""
        ran = False
        for entity in self._entities():
            if triggered is None or id(entity._cond) in triggered:
                if entity._dispatch():
                    ran = True
        return ran

    def _next_timer_ns(self) -> int | None:
        waits = [t.time_until_next_call() for n in self._nodes for t in n.timers]
        waits = [w for w in waits if w is not None]
        return min(waits) if waits else None

    @staticmethod
    def _wait(waitset, timeout_ns: int) -> set[int] | None:
        """Wait up to ``timeout_ns`` for a condition of ``waitset``: the ids of the conditions
        that triggered (empty: none did), or None when more triggered than it could tell (an
        entity attached meanwhile: then every entity is looked at). dds_waitset_wait returns the
        triggered conditions' attach arguments - cyclonedds' WaitSet.attach passes the address of
        a c_int it keeps per condition - so only those readers are taken from: a node with a dozen
        readers does not poll them all each time a 1 kHz topic wakes it (measured, planner_node
        beside sim_node, idle: 50 % of a core before, see test_transport_node)."""
        attached = list(waitset.attached)
        xs = (_ATTACH * (len(attached) + 1))()
        ret = waitset._waitset_wait(waitset._ref, xs, len(xs), int(timeout_ns))
        if ret < 0:
            from cyclonedds.core import DDSException
            raise DDSException(ret, f"Occurred while waiting in {waitset!r}")
        if ret > len(xs):
            return None
        by_address = {_ct.addressof(value): cond for cond, value in attached}
        found = [by_address.get(x) for x in xs[:ret]]
        if any(c is None for c in found):
            return None
        return {id(c) for c in found}

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Run what is ready, else wait up to ``timeout_sec`` (None: forever) for work."""
        ctx = self._context
        end = None if timeout_sec is None else _time.monotonic_ns() + int(timeout_sec * 1e9)
        while True:
            if not ctx.ok():
                raise ExternalShutdownException()
            fired = self._run_timers()
            now = _time.monotonic_ns()
            wait = self._SLICE_NS
            nxt = self._next_timer_ns()
            if nxt is not None:
                wait = min(wait, max(nxt, 0))
            if end is not None:
                wait = min(wait, max(end - now, 0))
            if fired:                 # a timer ran: what is ready too, without waiting (a timer
                wait = 0              # always due must not starve the readers)
            waitset = ctx.waitset
            if waitset is None:
                if self._dispatch(None):
                    return
                if end is not None and now >= end:
                    return
                _time.sleep(wait / 1e9)
                continue
            triggered = self._wait(waitset, wait)
            guard = ctx.guard
            if guard is not None and (triggered is None or id(guard) in triggered):
                guard.set(False)
            if ((triggered is None or triggered) and self._dispatch(triggered)) or fired:
                return
            if end is not None and _time.monotonic_ns() >= end:
                return

    def spin(self) -> None:
        while self._context.ok() and not self._is_shutdown:
            self.spin_once()


SingleThreadedExecutor = Executor
