"""planner_node watches its robot: why a job can not go on, and whether the sim confirms its end.

``RobotWatch.check()`` is called by the streamer before every setpoint and while it waits for
the end of a job. It returns a failure reason, or None:

- ``drive fault: <reason>`` when drive_status reports a fault (``fault`` not null or the state
  fault / fault_reaction_active);
- ``drive <state>: not operation_enabled`` when the drive left operation_enabled otherwise
  (quick_stop, disable);
- ``robot feedback lost: ...`` when no joint_states arrived for longer than ``timeout_s`` while
  this process was running. A pause of the checking thread itself (a stall of this process,
  SIGSTOP) restarts the clock: after it, the receive thread first delivers what arrived
  meanwhile, and only a robot that then stays silent counts as lost.

``confirm_end`` waits for the sim to confirm a finished stream: drive_status
``last_played_stamp_ns`` equal to the last streamed stamp and, for a job that ran to the end,
the measured pen tip (tool_pose) at C(1) within ``end_tolerance`` [m]. Its deadline is on the
sim's own clock (drive_status ``published_through_ns``): a sim that cannot keep up with real
time on a loaded machine plays every setpoint, later, and is waited for while its clock advances.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

FAULT_STATES = ("fault", "fault_reaction_active")
ENABLED = "operation_enabled"


def drive_refusal(drive: dict) -> str | None:
    """Why a new job can not start on a drive in this drive_status (None: it can, or unknown)."""
    state = drive.get("state")
    if drive.get("fault"):
        return f"drive is in {state}, not {ENABLED} ({drive['fault'].get('reason')})"
    if state is not None and state != ENABLED:
        return f"drive is in {state}, not {ENABLED}"
    return None


class RobotWatch:
    """Failure reasons from the feedback (see the module docstring).

    Parameters
    ----------
    feedback : ros.feedback.Feedback
        Supplies ``drive`` (the latest drive_status) and ``state_rx_ns`` (monotonic receive
        time of the latest joint_states, 0 before one).
    timeout_s : float
        ``feedback_timeout`` [s].
    """

    def __init__(self, feedback, timeout_s: float):
        self.fb = feedback
        self.timeout_ns = int(timeout_s * 1e9)
        self._alive = self._prev = time.monotonic_ns()

    def wait_ready(self, timeout: float, subscribers, stop, cancel) -> str | None:
        """Wait up to ``timeout`` [s] for fresh joint_states and a joint_setpoints subscriber
        (``subscribers()`` > 0): None when ready or once ``cancel`` is set (the caller reports
        the cancel), else why not (also when ``stop`` ended the wait early)."""
        fb = self.fb
        end = time.monotonic() + timeout
        while time.monotonic() < end and not stop.is_set():
            if cancel.is_set():
                return None
            fresh = time.monotonic_ns() - fb.state_rx_ns < self.timeout_ns
            if fresh and fb.has_state and subscribers() > 0:
                return None
            time.sleep(0.01)
        if time.monotonic_ns() - fb.state_rx_ns >= self.timeout_ns:
            return f"no joint_states within {timeout:g} s (is sim_node running?)"
        return f"no joint_setpoints subscriber within {timeout:g} s"

    def start(self) -> None:
        """Restart the liveness clock (a job begins)."""
        self._alive = self._prev = time.monotonic_ns()

    def check(self) -> str | None:
        now = time.monotonic_ns()
        if now - self._prev > self.timeout_ns // 2:      # this thread did not run: cannot judge
            self._alive = now
        self._prev = now
        drive = self.fb.drive
        fault = drive.get("fault")
        state = drive.get("state")
        if fault or state in FAULT_STATES:
            return f"drive fault: {fault.get('reason') if fault else state}"
        if state is not None and state != ENABLED:
            return f"drive {state}: not {ENABLED}"
        age = now - max(self.fb.state_rx_ns, self._alive)
        if age > self.timeout_ns:
            silent = (now - self.fb.state_rx_ns) * 1e-9 if self.fb.state_rx_ns else None
            return (f"robot feedback lost: no joint_states for "
                    f"{silent if silent is not None else age * 1e-9:.3f} s "
                    f"(feedback_timeout {self.timeout_ns * 1e-9:g} s)")
        return None


@dataclass(frozen=True)
class Confirmation:
    """The end of a stream as the sim confirmed it.

    Attributes
    ----------
    failure : str or None
        Why the job is not confirmed (None: confirmed).
    last_played_stamp_ns : int or None
        The sim's last played stamp when the wait ended.
    end_error_m : float or None
        |measured pen tip - C(1)| [m] (None when not checked).
    """

    failure: str | None
    last_played_stamp_ns: int | None
    end_error_m: float | None = None


def sim_clock_ns(drive: dict) -> int | None:
    """The sim's own time [ns, system clock] as of its last drive_status: the nominal time of
    the last cycle whose joint_states and tool_pose it had published (``published_through_ns``;
    None: not reported). A sim that cannot keep up with real time runs behind the wall clock and
    plays every setpoint later, on its own clock."""
    t = drive.get("published_through_ns")
    return int(t) if t is not None else None


def confirm_end(feedback, watch: RobotWatch, last_stamp_ns: int, settle_until_ns: int,
                timeout_ns: int, c1: np.ndarray | None, end_tolerance: float,
                poll_s: float = 0.005) -> Confirmation:
    """Wait until the sim played ``last_stamp_ns`` and the system clock passed
    ``settle_until_ns`` (a sim that shuts down once its stream ended has no clock to wait for).
    Not confirmed once the sim's own clock (``sim_clock_ns``, else the system clock)
    passed ``settle_until_ns + timeout_ns`` without it (a sim that runs late is waited for as
    long as its clock advances), or once its clock stood still for ``timeout_ns`` of wall time
    after that deadline; a watch failure ends the wait at once. Then, if ``c1`` (3,) is given,
    the last tool_pose must be within ``end_tolerance`` [m] of it."""
    deadline = settle_until_ns + timeout_ns
    played = None
    seen_sim, seen_at = None, time.monotonic_ns()
    while True:
        why = watch.check()
        if why is not None:
            return Confirmation(why, feedback.drive.get("last_played_stamp_ns"))
        played = feedback.drive.get("last_played_stamp_ns")
        now = time.time_ns()
        sim = sim_clock_ns(feedback.drive)
        if sim != seen_sim:
            seen_sim, seen_at = sim, time.monotonic_ns()
        sim_now = now if sim is None else sim
        if now >= settle_until_ns and played == last_stamp_ns:
            break
        stalled = time.monotonic_ns() - seen_at >= timeout_ns
        if sim_now >= deadline or (now >= deadline and (sim is None or stalled)):
            what = ("no drive_status with last_played_stamp_ns" if played is None else
                    f"the sim's last played setpoint is stamped {played}, "
                    f"{(last_stamp_ns - played) * 1e-6:.0f} ms before the last one sent")
            if sim is not None and sim_now < deadline:
                what += (f"; the sim's clock stood still for {timeout_ns * 1e-9:g} s at "
                         f"{(now - sim_now) * 1e-6:.0f} ms behind the system clock")
            return Confirmation(f"not confirmed: {what} (stamp {last_stamp_ns})", played)
        time.sleep(poll_s)
    if c1 is None:
        return Confirmation(None, played)
    tip = feedback.last_tool_point()
    if tip is None:
        return Confirmation("not confirmed: no tool_pose received after the last setpoint",
                            played)
    err = float(np.linalg.norm(np.asarray(tip) - np.asarray(c1)))
    if err > end_tolerance:
        return Confirmation(f"not confirmed: the measured pen tip ends {err * 1e3:.3f} mm from "
                            f"C(1) (end_tolerance {end_tolerance * 1e3:g} mm)", played, err)
    return Confirmation(None, played, err)
