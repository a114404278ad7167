"""1-DOF jerk-limited motions of a re-timing (``core.retime``): :class:`JerkMotion` (piecewise-constant
jerk phases), Ruckig's time-optimal motion (:func:`ruckig_motion`, position or velocity
interface) and the transition from a running state to a junction (:func:`transition_motion`:
above the feed cap the brake to the cap first)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["JerkMotion", "natural_speed", "ruckig_motion", "transition_motion", "velocity_change"]

# speed_at_distance: Newton steps on a phase's s(tau), from the guess at its start speed (bisection
# where a step leaves the bracket: 2^-40 of the phase at worst).
SPEED_NEWTON_STEPS = 40
SPEED_S_RTOL = 1e-14           # of max(|s|, 1): s(tau) this near s ends the search (and of the
                               # largest speed: a phase's lowest speed below -this is a reversal)


@dataclass(frozen=True)
class JerkMotion:
    """A 1-DOF motion of piecewise-constant jerk from t = 0, s = 0: phase start times ``t0`` and
    states ``s0``, ``v0``, ``a0``, jerks ``j`` (arrays of the phases); it ends at ``duration`` in
    (``s_end``, ``v_end``, a = 0)."""

    t0: np.ndarray
    s0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    j: np.ndarray
    duration: float
    s_end: float
    v_end: float

    def evaluate(self, t):
        """(s, v, a, j) at times t >= 0 [s]; t >= duration gives the end state exactly (j = 0)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(self.t0, t, side="right") - 1, 0, self.t0.size - 1)
        tau = t - self.t0[k]
        j, a0, v0, s0 = self.j[k], self.a0[k], self.v0[k], self.s0[k]
        a = a0 + j * tau
        v = np.maximum(v0 + tau * (a0 + 0.5 * j * tau), 0.0)
        s = s0 + tau * (v0 + tau * (0.5 * a0 + j * tau / 6.0))
        end = t >= self.duration
        return (np.where(end, self.s_end, s), np.where(end, self.v_end, v), np.where(end, 0.0, a),
                np.where(end, 0.0, j))

    def speed_at_distance(self, s: np.ndarray) -> np.ndarray:
        """Speed where the motion passes arc length s (0 <= s <= s_end): in the phase holding s
        (phase start distances rise, v >= 0), safeguarded Newton on the phase's cubic s(tau)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        length = np.maximum(np.append(self.t0[1:], self.duration) - self.t0, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            turn = np.where(self.j != 0.0, -self.a0 / self.j, -1.0)       # where a phase's speed turns
        low = np.where((turn > 0) & (turn < length), self.v0 + turn * (self.a0 + 0.5 * self.j * turn), self.v0)
        if np.any(low < -SPEED_S_RTOL * (np.max(np.abs(self.v0)) + 1.0)):   # s(t) not monotone (a brake
            lo, hi = np.zeros(s.size), np.full(s.size, self.duration)       # below v = 0): bisection in time
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                below = self.evaluate(mid)[0] < s
                lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
            return self.evaluate(hi)[1]
        k = np.clip(np.searchsorted(self.s0, s, side="right") - 1, 0, self.t0.size - 1)
        lo, hi = np.zeros(s.size), length[k]
        s0, v0, a0, j = self.s0[k], self.v0[k], self.a0[k], self.j[k]
        close = SPEED_S_RTOL * np.maximum(np.abs(s), 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = (s - s0) / v0                  # first guess: the phase's start speed
            tau = np.where(np.isfinite(tau) & (tau > 0.0) & (tau < hi), tau, 0.5 * hi)
            for _ in range(SPEED_NEWTON_STEPS):
                f = s0 + tau * (v0 + tau * (0.5 * a0 + j * tau / 6.0)) - s
                open_ = np.abs(f) > close            # (a point found stays: no bisection away from it)
                if not open_.any():
                    break
                lo, hi = np.where(open_ & (f < 0), tau, lo), np.where(open_ & (f > 0), tau, hi)
                step = tau - f / (v0 + tau * (a0 + 0.5 * j * tau))
                step = np.where(np.isfinite(step) & (step >= lo) & (step <= hi), step, 0.5 * (lo + hi))
                tau = np.where(open_, step, tau)
        return np.maximum(v0 + tau * (a0 + 0.5 * j * tau), 0.0)


def ruckig_motion(v0: float, a0: float, a_max: float, j_max: float, v_target: float, v_max: float,
                  distance: float | None = None) -> JerkMotion | None:
    """The time-optimal motion from (0, v0, a0) to (distance, v_target, 0) (position interface,
    velocity in [0, v_max]) or, with distance None, to (v_target, 0) (velocity interface);
    None where Ruckig finds none (the distance too short to brake)."""
    import ruckig
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v0], [a0]
    inp.target_velocity, inp.target_acceleration = [v_target], [0.0]
    inp.max_velocity, inp.min_velocity = [v_max], [0.0]
    inp.max_acceleration, inp.max_jerk = [a_max], [j_max]
    if distance is None:
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.target_position = [0.0]
    else:
        inp.target_position = [distance]
    traj = ruckig.Trajectory(1)
    try:
        res = ruckig.Ruckig(1).calculate(inp, traj)
    except ruckig.RuckigError:
        return None
    if res not in (ruckig.Result.Working, ruckig.Result.Finished):
        return None
    prof = traj.profiles[0][0]
    b = prof.brake
    rows = [(b.t[i], b.j[i], b.p[i], b.v[i], b.a[i]) for i in range(len(b.t)) if b.duration > 0 and b.t[i] > 0]
    rows += [(prof.t[i], prof.j[i], prof.p[i], prof.v[i], prof.a[i]) for i in range(7) if prof.t[i] > 0]
    if not rows:
        rows = [(0.0, 0.0, 0.0, v0, a0)]
    d, j, s, v, a = (np.array(col, dtype=float) for col in zip(*rows))
    t0 = np.concatenate([[0.0], np.cumsum(d)[:-1]])
    s_end = float(prof.p[7]) if distance is None else float(distance)
    return JerkMotion(t0=t0, s0=s, v0=v, a0=a, j=j, duration=float(traj.duration), s_end=s_end, v_end=float(v_target))


def natural_speed(st, j_max: float) -> float:
    """The speed a state (v, a) reaches taking its acceleration to 0 at once (jerk -+ j_max)."""
    return st.v + st.a * abs(st.a) / (2.0 * j_max)


def velocity_change(st, plim, v_target: float) -> JerkMotion | None:
    """The time-optimal change of a state to (v_target, a = 0): Ruckig's velocity interface, its
    velocity bound far above the state, the cap and the target."""
    return ruckig_motion(st.v, st.a, plim.a_max, plim.j_max, v_target, 2.0 * max(st.v, plim.v_max) + 1.0)


def _then(first: JerkMotion, second: JerkMotion) -> JerkMotion:
    """``first`` followed by ``second`` (which starts in first's end state)."""
    return JerkMotion(t0=np.concatenate([first.t0, second.t0 + first.duration]),
                      s0=np.concatenate([first.s0, second.s0 + first.s_end]), v0=np.concatenate([first.v0, second.v0]),
                      a0=np.concatenate([first.a0, second.a0]), j=np.concatenate([first.j, second.j]),
                      duration=first.duration + second.duration, s_end=first.s_end + second.s_end, v_end=second.v_end)


def transition_motion(st, plim, v_end: float, distance: float) -> JerkMotion | None:
    """From the state to (distance, v_end, a = 0) within [0, cap], |a| <= A, |j| <= J. Above the cap
    (or lifted above it by a > 0) the time-optimal brake to the cap at a = 0 comes first (Ruckig's
    velocity interface; its position interface brakes with a != 0 at the cap, longer), then the
    position-interface motion from there."""
    cap = plim.v_max
    if st.v + max(st.a, 0.0) ** 2 / (2.0 * plim.j_max) > cap:
        first = None
        for v_b in (cap, v_end):          # brake at once to the cap (else to v_end), then on to the junction
            brake = velocity_change(st, plim, v_b)
            first = first or brake
            if brake is not None and brake.s_end < distance:
                rest = ruckig_motion(v_b, 0.0, plim.a_max, plim.j_max, v_end, cap, distance - brake.s_end)
                if rest is not None:
                    return _then(brake, rest)
        # a junction before the brake's end (a running brake to it): braking straight to it is
        # taken if it is never faster than the brake to the cap
        direct = ruckig_motion(st.v, st.a, plim.a_max, plim.j_max, v_end, st.v + max(st.a, 0.0) ** 2 / (2.0 * plim.j_max),
                               distance)
        if direct is not None and first is not None and _never_faster(direct, first, cap):
            return direct
    return ruckig_motion(st.v, st.a, plim.a_max, plim.j_max, v_end, cap, distance)


def settled_transition_motion(st, plim, v_end: float, distance: float) -> JerkMotion | None:
    """A state still accelerating (a > 0) first ends its acceleration at once (jerk -J, to the
    speed that gives, at or below the cap), then the position-interface motion to (distance,
    v_end, a = 0): slower near the state than the time-optimal motion, which accelerates on and
    can pass a junction just ahead too fast. None where there is no such motion."""
    cap = plim.v_max
    if st.a <= 0.0:
        return None
    v_settled = natural_speed(st, plim.j_max)
    if v_settled > cap:
        return None
    first = velocity_change(st, plim, v_settled)
    if first is None or first.s_end >= distance:
        return None
    rest = ruckig_motion(first.v_end, 0.0, plim.a_max, plim.j_max, v_end, cap, distance - first.s_end)
    return None if rest is None else _then(first, rest)


def _never_faster(m: JerkMotion, brake: JerkMotion, cap: float) -> bool:
    """m's speed <= max(the brake's, cap) at every 0.25 ms (the brake: time-optimal to the cap)."""
    t = np.linspace(0.0, m.duration, max(int(m.duration / 2.5e-4), 2) + 1)
    return bool(np.all(m.evaluate(t)[1] <= np.maximum(brake.evaluate(t)[1], cap) * (1.0 + 1e-9)))
