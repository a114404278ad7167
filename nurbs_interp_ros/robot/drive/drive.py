"""The drive: CiA 402 states, command checks, coasting, the watchdog and the stop, per 1 ms cycle.

``Drive.cycle(now_ns, q_measured, setpoint)`` is called once per period with the cycle's nominal
time, the measured joint positions and the setpoint due this cycle (or None); it returns the
joint position to command. ``Drive.command(name, now_ns)`` applies a CiA 402 command (from any
thread). No clock is read inside: time is the ``now_ns`` passed in; motion advances one
``period_ns`` per cycle.

Motion (``DriveStatus.motion``):

- ``at_rest``: holds its position.
- ``streaming``: plays the setpoint of this cycle (operation_enabled only, after the checks).
- ``coasting``: a stream is active but no setpoint is due this cycle: the acceleration ramps to
  zero at the jerk limit, the velocity is kept (``motion.Coast``); if the drive is at rest then
  (see below) it holds the last setpoint exactly instead. The next setpoint resumes the stream
  (its checks are on the played stamps; the output steps from the coasted position to it) and
  the coasted cycles count as held.
- ``stopping``: the jerk-limited stop (``motion.plan_stop``), then ``at_rest``.

A stream is the sequence of played setpoints from its first one (start check) on. It ends when
the drive leaves operation_enabled or starts a stop, or when no setpoint is due for longer than
``watchdog_ns``: the expected next stamp ``last + period`` is overdue by
``now - buffer - (last + period) > watchdog``. If the drive is then at rest (|v| <=
``rest_velocity`` and |a| <= ``rest_acceleration`` on every joint) the stream simply ends (a
stop of the residual motion, no fault); otherwise the fault ``setpoint_stream_lost``.

Leaving operation_enabled while moving (quick_stop, shutdown, disable_operation,
disable_voltage) changes the state at once and runs the stop ramp in the new state (power kept
until rest, as option code 1/2 of 605Bh/605Ch); a fault runs it in fault_reaction_active and goes
to fault at rest. Setpoints are refused (counted) outside operation_enabled and while stopping.
The drive's own motion (coast, stop) keeps the acceleration and jerk limits; it is not checked
against the position limits.
"""
from __future__ import annotations

import threading

import numpy as np

from . import states as st
from .checks import SetpointChecker
from .config import DriveConfig
from .motion import Coast, MotionState, StopTrajectory, plan_stop
from .status import STREAM_LOST, DriveCounters, DriveOutput, DriveStatus, Fault, StopReport


class Drive:
    """A CiA 402 drive in cyclic synchronous position mode (see the module docstring).

    Parameters
    ----------
    config : DriveConfig
    q0 : array_like, shape (n,)
        Position the drive starts at rest at [rad].

    Notes
    -----
    The state starts as not_ready_to_switch_on; the first ``cycle`` takes transition 1 (and, with
    ``auto_enable``, 2, 3, 4). ``cycle``, ``command`` and ``status`` may be called from different
    threads (one lock).
    """

    def __init__(self, config: DriveConfig, q0):
        self.cfg = config
        self.joint_names = config.limits.joint_names
        n = len(self.joint_names)
        q0 = np.array(q0, float)
        if q0.shape != (n,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"q0 needs {n} finite joint positions, got {q0.tolist()}")
        self._T = config.period_ns * 1e-9
        self._lock = threading.Lock()
        self._checker = SetpointChecker(config.limits, config.limit_tolerance,
                                        config.start_tolerance, config.period_ns)
        self._state = st.NOT_READY_TO_SWITCH_ON
        self._fault: Fault | None = None
        self._hist = np.tile(q0, (3, 1))           # last three outputs, newest first, (3, n)
        self._mode = "at_rest"
        self._coast: Coast | None = None
        self._stop: StopTrajectory | None = None
        self._i = 0                                # cycles since the coast / stop began
        self._counts = {"played": 0, "refused": 0, "held": 0, "faults": 0}
        self._last_played: int | None = None
        self._last_refusal: str | None = None
        self._last_stop: StopReport | None = None
        self._changed = False

    # ------------------------------------------------------------------ commands
    def command(self, name: str, now_ns: int) -> st.Transition:
        """Apply CiA 402 command ``name`` (``states.COMMANDS``) at time ``now_ns``.

        Returns
        -------
        states.Transition
            Accepted (new state, transition numbers) or refused (reason; state unchanged; also
            kept as ``DriveStatus.last_refusal``).

        Raises
        ------
        ValueError
            For an unknown command name.
        """
        with self._lock:
            tr = st.apply_command(self._state, name)
            if not tr.accepted:
                self._last_refusal = tr.reason
                return tr
            leaving = self._state == st.OPERATION_ENABLED and tr.state != st.OPERATION_ENABLED
            if tr.state == st.SWITCH_ON_DISABLED and name == "fault_reset":
                self._fault = None
            self._set_state(tr.state)
            if leaving:
                self._begin_stop(name, now_ns)
            path = tr.path
            if name == "fault_reset" and self.cfg.auto_enable:
                path += self._auto_enable()
            return st.Transition(True, self._state, path)

    # ------------------------------------------------------------------ the cycle
    def cycle(self, now_ns: int, q_measured, setpoint: tuple[int, np.ndarray] | None = None
              ) -> DriveOutput:
        """One period: take ``setpoint`` (or not), check it, advance the motion by one period.

        Parameters
        ----------
        now_ns : int
            This cycle's nominal time [ns] (the clock the setpoint stamps are on).
        q_measured : array_like, shape (n,)
            Measured joint positions [rad] (for the start check).
        setpoint : (int, ndarray of shape (n,)) or None
            ``(stamp_ns, q)`` of the setpoint due this cycle, the newest due one.

        Returns
        -------
        DriveOutput
        """
        with self._lock:
            if self._state == st.NOT_READY_TO_SWITCH_ON:
                self._set_state(st.SWITCH_ON_DISABLED)          # transition 1
                if self.cfg.auto_enable:
                    self._auto_enable()
            played = None
            if setpoint is not None:
                played = self._take(now_ns, np.asarray(q_measured, float), *setpoint)
            if played is None:
                if self._mode == "streaming":
                    self._mode, self._i = "coasting", 0
                    s = self._stream_state()
                    if self._at_rest(s):                   # hold exactly (within the limits:
                        z = np.zeros_like(s.q)            # see DriveConfig.rest_velocity)
                        s = type(s)(s.q, z, z.copy())
                    self._coast = Coast(s, self.cfg.limits.jerk)
                if self._mode == "coasting":
                    self._watchdog(now_ns)
            q_out = self._advance(setpoint[1] if played is not None else None)
            self._hist[1:] = self._hist[:2].copy()
            self._hist[0] = q_out
            changed, self._changed = self._changed, False
            return DriveOutput(q_out.copy(), played, self._mode, self._state, changed)

    def status(self) -> DriveStatus:
        """Snapshot of the state, fault, motion, counters and the last played stamp."""
        with self._lock:
            return DriveStatus(self._state, self._fault, self._mode, DriveCounters(**self._counts),
                               self._last_played, self._last_refusal, self._last_stop)

    # ------------------------------------------------------------------ internals
    def _take(self, now_ns: int, q_meas: np.ndarray, stamp_ns: int, q) -> int | None:
        """Check and play one setpoint; its stamp if played, else None (refused or faulted)."""
        q = np.asarray(q, float)
        if q.shape != self._hist[0].shape:
            raise ValueError(f"setpoint needs {len(self.joint_names)} joint positions, "
                             f"got shape {q.shape}")
        stamp_ns = int(stamp_ns)
        why = None
        if self._state != st.OPERATION_ENABLED:
            why = f"state {self._state}"
        elif self._mode == "stopping":
            why = "stopping"
        elif self._last_played is not None and stamp_ns <= self._last_played:
            why = f"stamp {stamp_ns} not after the last played {self._last_played}"
        if why is not None:
            self._counts["refused"] += 1
            self._last_refusal = f"setpoint refused: {why}"
            return None
        chk = self._checker
        bad = chk.check(stamp_ns, q) if chk.active else chk.check_start(q, q_meas)
        if bad is not None:
            self._raise_fault(Fault.from_violation(bad, now_ns, stamp_ns), now_ns)
            return None
        chk.accept(stamp_ns, q)
        self._counts["played"] += 1
        if self._mode == "coasting":               # a gap inside the stream: its cycles were held
            self._counts["held"] += self._i
        self._last_played = stamp_ns
        self._mode, self._coast = "streaming", None
        return stamp_ns

    def _watchdog(self, now_ns: int) -> None:
        c = self.cfg
        overdue = now_ns - c.jitter_buffer_ns - (self._last_played + c.period_ns)
        if overdue <= c.watchdog_ns:
            return
        if not self._at_rest(self._coast.at(self._i * self._T)):   # the last output's state
            reason = (f"{STREAM_LOST}: next setpoint overdue {overdue * 1e-9:.4f} s > watchdog "
                      f"{c.watchdog_ns * 1e-9:g} s")
            self._raise_fault(Fault(STREAM_LOST, reason, None, overdue * 1e-9, c.watchdog_ns * 1e-9,
                                    now_ns, None), now_ns)
        else:
            self._begin_stop("stream_end", now_ns)

    def _stream_state(self) -> MotionState:
        """State to coast or stop from while streaming: the last output (the newest played
        setpoint) with the checked stream's v and a on the setpoints' stamps. Not the output's
        own differences: after a gap the stream resumes where the coast was not, and that step
        read as an acceleration would start the coast or stop far beyond every limit."""
        _, v, a = self._checker.state()
        return MotionState(self._hist[0].copy(), v, a)

    def _at_rest(self, s) -> bool:
        c = self.cfg
        return bool(np.all(np.abs(s.v) <= c.rest_velocity)
                    and np.all(np.abs(s.a) <= c.rest_acceleration))

    def _raise_fault(self, fault: Fault, now_ns: int) -> None:
        """Transition 13 and the fault reaction (the stop ramp)."""
        self._fault = fault
        self._counts["faults"] += 1
        self._changed = True
        self._set_state(st.FAULT_REACTION_ACTIVE)
        self._begin_stop("fault", now_ns)

    def _begin_stop(self, cause: str, now_ns: int) -> None:
        """End the stream; stop from the current output state (unless already stopping)."""
        self._checker.end_stream()
        if self._mode == "stopping":
            return
        if self._mode == "coasting":
            start = self._coast.at(self._i * self._T)
        elif self._mode == "streaming":
            start = self._stream_state()
        else:                                      # at rest already: a stop of no time
            self._last_stop = StopReport(cause, now_ns, 0.0)
            self._finish_stop()
            return
        lim = self.cfg.limits
        self._stop = plan_stop(start, lim.acceleration, lim.jerk, self.cfg.stop_synchronization)
        self._mode, self._i, self._coast = "stopping", 0, None
        self._last_stop = StopReport(cause, now_ns, self._stop.duration_s)

    def _finish_stop(self) -> None:
        self._mode, self._stop = "at_rest", None
        if self._state == st.FAULT_REACTION_ACTIVE:
            self._set_state(st.FAULT)                     # transition 14

    def _advance(self, q_played) -> np.ndarray:
        """This cycle's output sample [rad], (n,)."""
        if self._mode == "streaming":
            return np.asarray(q_played, float)
        self._i += 1
        if self._mode == "coasting":
            return self._coast.at(self._i * self._T).q
        if self._mode == "stopping":
            s = self._stop.at(self._i * self._T)
            if self._i * self._T >= self._stop.duration_s:
                self._finish_stop()
            return s.q
        return self._hist[0].copy()

    def _set_state(self, state: str) -> None:
        if state != self._state:
            self._state = state
            self._changed = True

    def _auto_enable(self) -> tuple[int, ...]:
        """``enable`` from switch_on_disabled (auto_enable); the transitions taken."""
        tr = st.apply_command(self._state, "enable")
        self._set_state(tr.state)
        return tr.path
