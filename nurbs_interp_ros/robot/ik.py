"""Inverse kinematics of the pen frame (damped Newton on the SE(3) log) and the plan check."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .config import IkConfig, LimitsConfig, RobotConfig
from .model import RobotModel, manipulability


class PlanRejected(ValueError):
    """A joint plan that must not be streamed. Attributes name where and why."""

    partial = None   # for 'unreachable': the JointPlan solved before the failing setpoint

    def __init__(self, index: int, time: float, joint: str | None, reason: str,
                 value: float = float("nan"), limit: float = float("nan"), detail: str = ""):
        self.index, self.time, self.joint, self.reason = int(index), float(time), joint, reason
        self.value, self.limit, self.detail = float(value), float(limit), detail
        where = f"joint {joint}" if joint else "all joints"
        msg = (f"plan rejected at setpoint {self.index} (t = {self.time:.3f} s), {where}: {reason}"
               f" (value {self.value:.6g}, limit {self.limit:.6g})")
        super().__init__(msg + (f"; {detail}" if detail else ""))


@dataclass(frozen=True)
class IkResult:
    q: np.ndarray
    position_error: float     # [m]
    rotation_error: float     # [rad]
    iterations: int
    manipulability: float     # model.manipulability of the pen Jacobian at q
    converged: bool


@dataclass(frozen=True)
class JointPlan:
    """Per-setpoint IK output: joints (N, 6) and what the solver achieved."""

    t: np.ndarray
    q: np.ndarray
    targets: np.ndarray          # (N, 3) pen-tip targets in the base frame [m]
    position_error: np.ndarray   # (N,) [m]
    rotation_error: np.ndarray   # (N,) [rad]
    iterations: np.ndarray       # (N,)
    manipulability: np.ndarray   # (N,)


_EYE6 = np.eye(6)
try:        # the gufunc np.linalg.solve calls, without its per-call checks (5x faster on 6 x 6;
    # the damped normal matrix here is symmetric positive definite, never singular)
    from numpy.linalg._umath_linalg import solve1 as _solve
except ImportError:             # pragma: no cover - a numpy without it
    _solve = np.linalg.solve


class PenIk:
    """Pose IK for the pen frame of a RobotModel."""

    def __init__(self, robot: RobotModel, cfg: IkConfig | None = None):
        self.robot, self.cfg = robot, cfg or RobotConfig().ik
        self._m, self._d = robot.model, robot.model.createData()

    def solve(self, target: pin.SE3, q0: np.ndarray, max_iterations: int | None = None) -> IkResult:
        """Newton steps dq = -(Jl^T Jl + lam I)^-1 Jl^T e with e = log6(oMf^-1 oMd)."""
        cfg, m, d, fid = self.cfg, self._m, self._d, self.robot.pen_fid
        n_max = cfg.max_iterations if max_iterations is None else max_iterations
        q = np.array(q0, float)
        tol = cfg.tolerance
        it = 0
        while True:
            pin.computeJointJacobians(m, d, q)           # also forward kinematics
            pin.updateFramePlacement(m, d, fid)
            jac = pin.getFrameJacobian(m, d, fid, pin.ReferenceFrame.LOCAL)
            omf = d.oMf[fid]
            imd = omf.actInv(target)
            err = pin.log6(imd).vector
            dp, er = target.translation - omf.translation, err[3:]
            perr = math.sqrt(dp.dot(dp))                # = np.linalg.norm, without its overhead
            rerr = math.sqrt(er.dot(er))
            if (perr <= tol and rerr <= tol) or it >= n_max:
                break
            jl = pin.Jlog6(imd.inverse()) @ jac          # d err / d q = -jl
            lam = cfg.damping + 1e-3 * float(err.dot(err))
            dq = _solve(jl.T @ jl + lam * _EYE6, jl.T @ err)
            step = float(abs(dq).max())
            if step > cfg.max_step:
                dq *= cfg.max_step / step
            q = pin.integrate(m, q, dq)
            it += 1
        ok = perr <= cfg.residual_max and rerr <= cfg.residual_max
        return IkResult(q, perr, rerr, it, manipulability(jac), ok)

    def solve_path(self, targets: np.ndarray, rotation: np.ndarray, t: np.ndarray,
                   q_start: np.ndarray | None = None) -> JointPlan:
        """IK for every setpoint: the first from ``q_start`` (home), then warm started from the
        previous two extrapolated (2 q[k-1] - q[k-2]: off by ~qdd T^2, one Newton step less than
        from q[k-1] on a 1 kHz path).

        Raises PlanRejected(reason='unreachable') at the first setpoint that does not converge.
        """
        targets = np.asarray(targets, float)
        n = len(targets)
        q_prev = np.array(self.robot.home if q_start is None else q_start, float)
        q_prev2 = q_prev
        qs = np.empty((n, 6))
        pe, re_, its, man = np.empty(n), np.empty(n), np.empty(n, int), np.empty(n)
        rot = np.asarray(rotation, float)
        for k in range(n):
            target = pin.SE3(rot, targets[k])
            res = self.solve(target, 2.0 * q_prev - q_prev2, self.cfg.first_max_iterations if k == 0 else None)
            if not res.converged and k > 0:   # retry harder before giving up
                res = self.solve(target, res.q, self.cfg.first_max_iterations)
            if not res.converged:
                exc = PlanRejected(
                    k, t[k], None, "unreachable: IK did not converge", max(
                        res.position_error, res.rotation_error), self.cfg.residual_max,
                    f"target {np.round(targets[k], 6).tolist()} m, residual "
                    f"{res.position_error:.3g} m / {res.rotation_error:.3g} rad")
                exc.partial = JointPlan(np.asarray(t[:k], float), qs[:k], targets[:k], pe[:k],
                                        re_[:k], its[:k], man[:k])   # solved prefix
                raise exc
            qs[k], pe[k], re_[k], its[k], man[k] = (res.q, res.position_error,
                                                      res.rotation_error, res.iterations,
                                                      res.manipulability)
            q_prev2, q_prev = q_prev, res.q
        return JointPlan(np.asarray(t, float), qs, targets, pe, re_, its, man)


def effective_position_limits(robot: RobotModel, limits: LimitsConfig) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = robot.lower + limits.position_margin, robot.upper - limits.position_margin
    if limits.position_lower:
        lo = np.maximum(lo, np.asarray(limits.position_lower, float))
    if limits.position_upper:
        hi = np.minimum(hi, np.asarray(limits.position_upper, float))
    return lo, hi


def joint_derivatives(q: np.ndarray, period: float, rest_end: bool = True
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Velocities (backward differences, v[0] = 0) and accelerations (second differences, at rest
    before the first setpoint and, if ``rest_end``, after the last) of a (N, 6) joint plan."""
    qp = np.vstack([q[:1], q, q[-1:]])
    v = np.diff(q, axis=0, prepend=q[:1]) / period
    a = (qp[2:] - 2.0 * qp[1:-1] + qp[:-2]) / period ** 2
    if not rest_end:
        a[-1] = a[-2] if len(a) > 1 else 0.0
    return v, a


def first_violation(q: np.ndarray, v: np.ndarray, a: np.ndarray, man: np.ndarray, robot: RobotModel,
                    limits: LimitsConfig) -> tuple | None:
    """The earliest violation among joint rows q (N, 6) with their velocities v, accelerations a
    (N, 6) and manipulability man (N,): (row, joint index or None, reason, value, limit, kinds of
    violation found), or None. Position limits, joint velocity (URDF x velocity_scale), joint
    acceleration (configured), the manipulability floor; ties go to that order."""
    lo, hi = effective_position_limits(robot, limits)
    vmax = robot.velocity_limit * limits.velocity_scale
    amax = np.asarray(limits.acceleration, float)
    cands = []

    def first(mask: np.ndarray, reason: str, values: np.ndarray, lim: np.ndarray):
        if mask.any():
            k, j = np.argwhere(mask)[0]
            cands.append((int(k), int(j), reason, values[k, j], lim[j]))
    first(q < lo, "joint position below lower limit", q, lo)
    first(q > hi, "joint position above upper limit", q, hi)
    first(np.abs(v) > vmax, "joint velocity beyond URDF limit (branch flip?)", np.abs(v), vmax)
    first(np.abs(a) > amax, "joint acceleration beyond configured limit", np.abs(a), amax)
    low = man < limits.manipulability_floor
    if low.any():
        k = int(np.argmax(low))
        cands.append((k, None, "near-singular pose: manipulability below floor", man[k],
                      limits.manipulability_floor))
    if not cands:
        return None
    return (*min(cands, key=lambda c: c[0]), len(cands))


def check_continuation(q: np.ndarray, before: tuple, q_next: np.ndarray | None, man: np.ndarray,
                       robot: RobotModel, limits: LimitsConfig, period: float, index0: int) -> None:
    """Check joint rows q (N, 6) that follow the two setpoints ``before`` (q at -2 and -1, checked
    already), as the plan check does: velocity by backward differences, acceleration by second
    differences, the last one's with ``q_next`` after it (None: at rest after it). Raises
    PlanRejected naming setpoint ``index0`` + row (its time: that index x period)."""
    qp = np.vstack([before[0], before[1], q, q[-1:] if q_next is None else np.asarray(q_next)[None, :]])
    v = (qp[2:-1] - qp[1:-2]) / period
    a = (qp[3:] - 2.0 * qp[2:-1] + qp[1:-2]) / period ** 2
    hit = first_violation(q, v, a, man, robot, limits)
    if hit is not None:
        k, j, reason, val, lim, kinds = hit
        raise PlanRejected(index0 + k, (index0 + k) * period, None if j is None else robot.joint_names[j],
                           reason, val, lim, f"{kinds} kind(s) of violation")


def check_plan(plan: JointPlan, robot: RobotModel, limits: LimitsConfig, period: float,
               rest_end: bool = True) -> dict:
    """Raise PlanRejected at the earliest violation; else return the plan's extreme values.
    ``rest_end=False`` for a prefix of a plan (no stop assumed after its last setpoint)."""
    q = plan.q
    v, a = joint_derivatives(q, period, rest_end)
    vmax = robot.velocity_limit * limits.velocity_scale
    amax = np.asarray(limits.acceleration, float)
    hit = first_violation(q, v, a, plan.manipulability, robot, limits)
    if hit is not None:
        k, j, reason, val, lim, kinds = hit
        raise PlanRejected(k, plan.t[k], None if j is None else robot.joint_names[j], reason,
                           val, lim, f"{kinds} kind(s) of violation in the plan")
    return {
        "max_abs_velocity": np.abs(v).max(axis=0).tolist(),
        "max_abs_acceleration": np.abs(a).max(axis=0).tolist(),
        "max_velocity_ratio": float((np.abs(v) / vmax).max()),
        "max_acceleration_ratio": float((np.abs(a) / amax).max()),
        "min_manipulability": float(plan.manipulability.min()),
        "max_position_residual_m": float(plan.position_error.max()),
        "max_rotation_residual_rad": float(plan.rotation_error.max()),
        "mean_iterations": float(plan.iterations.mean()),
    }
