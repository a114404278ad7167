"""How the nodes run and stop: SIGINT/SIGTERM taken over from rclpy, threads stopped in order.

rclpy's own handlers (``rclpy.init`` default) shut the context down the moment a signal
arrives, while a node's threads still publish (the sim's 1 kHz loop, the planner's streamer):
their next publish raises RCLError "publisher's context is invalid", and spin raises
KeyboardInterrupt / ExternalShutdownException into whatever the main thread was doing. So
``run_node`` initialises rclpy with ``signal_handler_options=NO`` and installs its own handlers
for SIGINT and SIGTERM (also when the shell started the process with SIGINT ignored, as it does
for a background job). A handler only records the signal; the main thread, which spins with a
timeout, then asks the node to stop in order (``node.shutdown(spin)``: it stops its own threads
while its callbacks keep running), destroys the node and only then shuts the context down.

A second SIGINT or SIGTERM while the node stops does not cut the stop short; it is logged.
Under ``ros2 launch`` one Ctrl-C in the terminal already delivers SIGINT twice (the terminal
sends it to the whole process group, launch forwards its own), so a repeat cannot mean "hurry".
The stop is bounded by the node's ``shutdown_timeout`` parameter anyway (planner 4 s, sim 2 s;
measured 1-3 s for a job in motion on a loaded 2-core machine, README), inside launch's 5 s
before it escalates to SIGTERM and then SIGKILL; SIGKILL ends the process at once, and the sim's
drive then sees the stream stop.

Exit codes of ``run_node``: 0 after an orderly stop; 1 if the node's stop did not end within
its ``shutdown_timeout`` or the context was shut down under the node (e.g. the sim loop died).
A node that fails to start raises (Python's traceback, exit code 1).

The same code is right under real rclpy (Jazzy: ``rclpy.init(signal_handler_options=...)``,
``SingleThreadedExecutor.spin_once(timeout_sec=...)``, ``Publisher.wait_for_all_acked(Duration)``)
and on the embedded transport, which mimics rclpy's signal semantics.
"""
from __future__ import annotations

import signal
import time
from typing import Any, Callable

SIGNALS = (signal.SIGINT, signal.SIGTERM)
SPIN_SLICE = 0.1      # [s] the main thread runs Python's signal handlers at least this often


class StopFlag:
    """A stop request that a signal handler may set: no lock. Python runs a handler again when
    a second signal comes while the first one's handler runs (launch and shells send SIGINT
    twice); a threading.Event's set in both waited for the lock the first one held, for ever.
    The loops that wait for it poll ``is_set`` between bounded spins."""

    def __init__(self) -> None:
        self._set = False

    def set(self) -> None:
        self._set = True

    def is_set(self) -> bool:
        return self._set


class StopRequest:
    """SIGINT/SIGTERM handlers that only record the signal (``event``, ``received``)."""

    def __init__(self) -> None:
        self.event = StopFlag()
        self.received: list[int] = []
        self._previous: dict[int, Any] = {}

    def _handler(self, signum: int, frame: Any) -> None:
        self.received.append(signum)
        self.event.set()

    def install(self) -> None:
        for signum in SIGNALS:
            self._previous[signum] = signal.signal(signum, self._handler)

    def uninstall(self) -> None:
        for signum, previous in self._previous.items():
            if signal.getsignal(signum) == self._handler:
                signal.signal(signum, previous)
        self._previous.clear()


def signal_name(signum: int) -> str:
    return signal.Signals(signum).name


def wait_for_acks(ros: Any, publisher: Any, timeout_s: float) -> bool:
    """``publisher.wait_for_all_acked`` with either transport's signature (rclpy: a Duration)."""
    if ros.embedded:
        return publisher.wait_for_all_acked(timeout_sec=timeout_s)
    return publisher.wait_for_all_acked(ros.rclpy.duration.Duration(seconds=timeout_s))


_DOCS: dict[str, dict[str, Any]] = {}


def parameter_descriptor(ros: Any, node: str, name: str) -> Any:
    """rcl_interfaces/ParameterDescriptor with the parameter's description and unit from its
    params file (ros.param_docs), for ``ros2 param describe``."""
    if node not in _DOCS:
        from .param_docs import param_docs
        _DOCS[node] = {d.name: d for d in param_docs(node)}
    doc = _DOCS[node][name]
    text = f"{doc.description} [{doc.unit}]" if doc.unit else doc.description
    return ros.get_message("rcl_interfaces/msg/ParameterDescriptor")(description=text)


def run_node(ros: Any, make_node: Callable[[], Any], args: Any = None) -> int:
    """Init rclpy without its signal handlers, run ``make_node()`` until SIGINT/SIGTERM, then
    ``node.shutdown(spin)`` (True: stopped in order), destroy the node, shut the context down.
    Returns the exit code (module docstring)."""
    rclpy = ros.rclpy
    request = StopRequest()
    request.install()          # before init: a signal during start-up also ends in order
    node = executor = None
    code = 0
    try:
        rclpy.init(args=args, signal_handler_options=ros.SignalHandlerOptions.NO)
        node = make_node()
        log = node.get_logger()
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        try:
            while not request.event.is_set():
                executor.spin_once(timeout_sec=SPIN_SLICE)
        except ros.ExternalShutdownException:
            log.error("the context was shut down under the node; exiting")
            code = 1
            return code
        seen = len(request.received)
        log.info(f"{', '.join(map(signal_name, request.received[:seen]))}: shutting down")

        def spin(seconds: float) -> None:
            nonlocal seen
            try:
                executor.spin_once(timeout_sec=min(seconds, SPIN_SLICE))
            except ros.ExternalShutdownException:     # (the sim loop died meanwhile)
                time.sleep(min(seconds, SPIN_SLICE))
            for signum in request.received[seen:]:
                log.info(f"{signal_name(signum)} again while shutting down: the stop goes on "
                         "(bounded by shutdown_timeout)")
            seen = len(request.received)

        if not node.shutdown(spin):
            code = 1
    finally:
        if executor is not None:
            executor.shutdown()
        if code != 0:           # a thread may still publish: into an invalid context (RCLError,
            rclpy.try_shutdown()    # which the threads take quietly), not a destroyed publisher
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        request.uninstall()
    return code

