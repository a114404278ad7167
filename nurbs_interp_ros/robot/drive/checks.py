"""Command checks on every played setpoint, as a robot real-time interface makes them.

The checked sequence is the stream's *played setpoints by their stamps*: the setpoints the drive
took, each at its own ``header.stamp``, not the drive's 1 kHz output. Cycles without a due
setpoint (held, coasted) add no sample, and a setpoint that was skipped (a newer one was due in
the same cycle) is not a sample either. Velocity, acceleration and jerk are the backward divided
differences of the last four samples on their stamps::

    v = [q0, q1]   a = 2 [q0, q1, q2]   j = 6 [q0, q1, q2, q3]     (q0 newest)

On the 1 ms grid these are the usual backward differences (q0 - q1)/T, (q0 - 2 q1 + q2)/T^2,
(q0 - 3 q1 + 3 q2 - q3)/T^3. A missing stamp widens the spacing instead of repeating a sample,
so a gap in a feasible stream creates no false violation: the k-th divided difference of samples
of any trajectory whose k-th derivative is C^0 (piecewise continuous, for the jerk) equals that
derivative averaged with a non-negative B-spline kernel of unit mass, so
``|6 [q0..q3]| <= max |q'''|`` whatever the spacing (likewise for v and a).

A stream starts at rest: its first setpoint must equal the measured position within
``start_tolerance`` [rad], and the samples before it are taken as copies of it (at rest) at
stamps ``s0 - k T``, so the first setpoints' a and j are measured against rest.

v, a and j may exceed their limits by the relative ``tolerance`` (rounding of the client's
trajectory); positions are checked against the limits exactly. The first violation on a setpoint
is reported in the order position, velocity, acceleration, jerk; within one quantity, the joint
with the largest ratio to its limit.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .cycle import PERIOD_NS

QUANTITIES = (("joint_position_violation", "rad"), ("joint_velocity_violation", "rad/s"),
              ("joint_acceleration_violation", "rad/s^2"), ("joint_jerk_violation", "rad/s^3"))
START_VIOLATION = "start_position_violation"


def fmt_pair(value: float, limit: float) -> tuple[str, str]:
    """``value`` and ``limit`` with 4 significant digits, more if needed to tell them apart."""
    for digits in range(4, 18):
        a, b = (np.format_float_positional(x, precision=digits, unique=False, fractional=False,
                                           trim="-") for x in (value, limit))
        if a != b:
            return a, b
    return a, b


@dataclass(frozen=True)
class Violation:
    """A setpoint that a command check refuses.

    Attributes
    ----------
    code : str
        ``joint_position_violation``, ``joint_velocity_violation``,
        ``joint_acceleration_violation``, ``joint_jerk_violation`` or ``start_position_violation``.
    joint : str
        The joint's name.
    value : float
        The offending value (signed; for the start check ``|q_setpoint - q_measured|``).
    limit : float
        The configured limit it is compared with, signed like ``value`` (the tolerance not added).
    unit : str
    """

    code: str
    joint: str
    value: float
    limit: float
    unit: str

    @property
    def reason(self) -> str:
        """E.g. ``joint_velocity_violation: elbow_joint 3.41 rad/s > 3.14``."""
        v, lim = fmt_pair(self.value, self.limit)
        rel = "<" if self.value < self.limit else ">"
        return f"{self.code}: {self.joint} {v} {self.unit} {rel} {lim}"


@dataclass(frozen=True)
class DriveLimits:
    """Joint limits the drive enforces; arrays of shape (n,) in the order of ``joint_names``.

    Attributes
    ----------
    joint_names : tuple of str
    lower, upper : ndarray, shape (n,)
        Position limits [rad].
    velocity : ndarray, shape (n,)
        [rad/s], > 0.
    acceleration : ndarray, shape (n,)
        [rad/s^2], > 0; also the stop ramp's limit.
    jerk : ndarray, shape (n,)
        [rad/s^3], > 0; also the stop ramp's limit.
    """

    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def __post_init__(self):
        n = len(self.joint_names)
        object.__setattr__(self, "joint_names", tuple(str(s) for s in self.joint_names))
        for name in ("lower", "upper", "velocity", "acceleration", "jerk"):
            arr = np.array(getattr(self, name), float)
            if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"drive limits: {name} needs {n} finite values, "
                                 f"got {arr.tolist()}")
            if name in ("velocity", "acceleration", "jerk") and np.any(arr <= 0.0):
                raise ValueError(f"drive limits: {name} must be > 0, got {arr.tolist()}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if np.any(self.lower >= self.upper):
            raise ValueError(f"drive limits: lower {self.lower.tolist()} must be below upper "
                             f"{self.upper.tolist()}")

    @classmethod
    def from_robot(cls, robot, limits, jerk, acceleration=()) -> "DriveLimits":
        """From a RobotModel (URDF position and velocity limits) and its LimitsConfig.

        Parameters
        ----------
        robot : RobotModel
            Supplies ``joint_names``, ``lower``, ``upper``, ``velocity_limit`` (URDF).
        limits : LimitsConfig
            ``position_lower/upper/margin`` tighten the position limits as for the plan check;
            ``acceleration`` is used when ``acceleration`` is empty.
        jerk : sequence of float, shape (n,)
            [rad/s^3].
        acceleration : sequence of float, shape (n,) or empty
            [rad/s^2]; empty = ``limits.acceleration``.
        """
        from ..ik import effective_position_limits  # noqa: PLC0415 - pinocchio only when used

        lo, hi = effective_position_limits(robot, limits)
        acc = acceleration if len(acceleration) else limits.acceleration
        return cls(tuple(robot.joint_names), lo, hi, robot.velocity_limit, acc, jerk)


@dataclass
class SetpointChecker:
    """Divided-difference checks over one stream of played setpoints (see the module docstring).

    Parameters
    ----------
    limits : DriveLimits
    tolerance : float
        Relative allowance on the velocity, acceleration and jerk limits (0.01 = 1 %).
    start_tolerance : float
        Largest ``|q_first - q_measured|`` [rad] for the first setpoint of a stream.
    period_ns : int
        Spacing of the rest samples seeded before a stream's first setpoint.
    """

    limits: DriveLimits
    tolerance: float = 0.01
    start_tolerance: float = 1e-4
    period_ns: int = PERIOD_NS
    _t: np.ndarray = field(init=False, repr=False)     # (3,) stamps [ns], newest first
    _q: np.ndarray = field(init=False, repr=False)     # (3, n) setpoints, newest first
    active: bool = field(init=False, default=False)    # a stream has started

    def __post_init__(self):
        if not self.tolerance >= 0.0 or not self.start_tolerance >= 0.0:
            raise ValueError(f"tolerance {self.tolerance} and start_tolerance "
                             f"{self.start_tolerance} must be >= 0")
        n = len(self.limits.joint_names)
        self._t = np.zeros(3, np.int64)
        self._q = np.zeros((3, n))

    @property
    def last_stamp_ns(self) -> int | None:
        """Stamp of the newest accepted setpoint of the stream (None before one)."""
        return int(self._t[0]) if self.active else None

    def end_stream(self) -> None:
        """The next setpoint starts a new stream (start check, rest history)."""
        self.active = False

    def check_start(self, q: np.ndarray, q_measured: np.ndarray) -> Violation | None:
        """First setpoint of a stream: position limits, then equal to ``q_measured`` (n,)."""
        bad = self._position(q)
        if bad is not None:
            return bad
        dev = np.abs(q - q_measured)
        j = int(np.argmax(dev))
        if dev[j] > self.start_tolerance:
            return Violation(START_VIOLATION, self.limits.joint_names[j], float(dev[j]),
                             self.start_tolerance, "rad")
        return None

    def derivatives(self, stamp_ns: int, q: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v, a, j), each (n,), of the stream extended by setpoint ``q`` (n,) at ``stamp_ns``."""
        t = np.concatenate([[stamp_ns], self._t]).astype(np.int64)
        s = (t[0] - t) * 1e-9                        # seconds before the new stamp, (4,)
        p = np.vstack([q, self._q])                   # (4, n), newest first
        d1 = (p[:3] - p[1:4]) / (s[1:4] - s[:3])[:, None]
        d2 = (d1[:2] - d1[1:3]) / (s[2:4] - s[:2])[:, None]
        d3 = (d2[0] - d2[1]) / (s[3] - s[0])
        return d1[0], 2.0 * d2[0], 6.0 * d3

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, a), each (n,), of the stream at its newest setpoint: the quadratic through the
        last three played setpoints on their stamps (the checked derivatives, so within the
        limits; the rest history before a stream's first setpoints)."""
        s = (self._t[0] - self._t) * 1e-9          # seconds before the newest stamp (in ns first:
        q = self._q                                  # absolute stamps as float lose ~0.4 us)
        d01 = (q[0] - q[1]) / s[1]
        d12 = (q[1] - q[2]) / (s[2] - s[1])
        dd = (d01 - d12) / s[2]
        return q[0].copy(), d01 + dd * s[1], 2.0 * dd

    def check(self, stamp_ns: int, q: np.ndarray) -> Violation | None:
        """Checks of setpoint ``q`` (n,) at ``stamp_ns`` against the stream so far (no change)."""
        bad = self._position(q)
        if bad is not None:
            return bad
        lim = self.limits
        for (code, unit), value, limit in zip(QUANTITIES[1:], self.derivatives(stamp_ns, q),
                                              (lim.velocity, lim.acceleration, lim.jerk)):
            ratio = np.abs(value) / limit
            j = int(np.argmax(ratio))
            if ratio[j] > 1.0 + self.tolerance:
                return Violation(code, lim.joint_names[j], float(value[j]),
                                 float(np.copysign(limit[j], value[j])), unit)
        return None

    def accept(self, stamp_ns: int, q: np.ndarray) -> None:
        """Append a played setpoint; the first of a stream seeds the rest history."""
        if not self.active:
            self._t[:] = stamp_ns - np.arange(3) * self.period_ns
            self._q[:] = q
            self.active = True
            return
        self._t[1:] = self._t[:2].copy()
        self._q[1:] = self._q[:2].copy()
        self._t[0], self._q[0] = stamp_ns, q

    def _position(self, q: np.ndarray) -> Violation | None:
        lim = self.limits
        below, above = lim.lower - q, q - lim.upper
        over = np.maximum(below, above)
        j = int(np.argmax(over))
        if over[j] > 0.0:
            bound = lim.lower[j] if below[j] > 0.0 else lim.upper[j]
            return Violation(QUANTITIES[0][0], lim.joint_names[j], float(q[j]), float(bound), "rad")
        return None
