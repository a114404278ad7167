"""MuJoCo simulation of the arm with CSP-mode position drives at 1 kHz.

Each cycle takes the newest joint setpoint (or holds the last one, counted) and steps 1 ms. The
drive is a MuJoCo position actuator per joint (tau = kp (ctrl - q) - kv qd, limited to the URDF
effort); velocity feed-forward (CiA 402 velocity offset) is folded into ctrl as kv/kp * qd_ff with
qd_ff the setpoint difference, gravity compensation is MuJoCo's actuator-routed gravcomp, and an
optional inertial torque offset M(q) qdd_ff is folded in as tau_ff/kp.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .config import RobotConfig
from .model import PEN_FRAME, RobotModel, build_mujoco_model


_ZERO6 = np.zeros(6)
_ZERO6.flags.writeable = False          # the feed-forwards while holding (never written)


def _index(ids) -> slice | np.ndarray:
    """A slice where the indices run contiguously (numpy copies it without a fancy-index
    gather: the 1 kHz step reads and writes six of them), else the index array."""
    ids = [int(i) for i in ids]
    if ids == list(range(ids[0], ids[0] + len(ids))):
        return slice(ids[0], ids[0] + len(ids))
    return np.array(ids)


@dataclass(frozen=True)
class SimState:
    cycle: int             # cycles stepped so far
    time: float            # simulated time [s]
    q: np.ndarray          # measured joint positions [rad]
    qd: np.ndarray         # measured joint velocities [rad/s]
    pen: np.ndarray        # pen-tip site position in the base frame [m]
    q_cmd: np.ndarray      # setpoint used this cycle
    stamp: float | None    # stamp of that setpoint (None while holding)
    held: bool             # True if no new setpoint arrived for this cycle
    torque: np.ndarray     # actuator torques [N m]


class DriveSim:
    """``push_setpoint(q, stamp)`` from any thread; ``step()`` once per period."""

    def __init__(self, cfg: RobotConfig | None = None, q0=None, robot: RobotModel | None = None):
        import mujoco  # noqa: PLC0415

        self._mj = mujoco
        self.cfg = cfg = cfg or RobotConfig()
        self.robot = robot or RobotModel(cfg.model)
        self.model = build_mujoco_model(cfg.model, cfg.placement, cfg.sim, self.robot)
        self.data = mujoco.MjData(self.model)
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n)
               for n in self.robot.joint_names]
        self._qadr = _index([self.model.jnt_qposadr[i] for i in ids])
        self._vadr = _index([self.model.jnt_dofadr[i] for i in ids])
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, PEN_FRAME)
        acts = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"drive_{n}")
                for n in self.robot.joint_names]
        self._act = _index(acts)
        self.period = float(self.model.opt.timestep)
        self._kp, self._kv = np.asarray(cfg.sim.kp, float), np.asarray(cfg.sim.kv, float)
        self._damp = np.asarray(cfg.sim.damping, float)
        self._kv_over_kp = self._kv / self._kp
        self._tau, self._acc = np.zeros(self.model.nv), np.zeros(self.model.nv)   # step's buffers
        self._lock = threading.Lock()
        self.reset(self.robot.home if q0 is None else q0)

    # ------------------------------------------------------------------ state
    def reset(self, q0) -> None:
        """At rest at ``q0``; the setpoint history starts there."""
        mj = self._mj
        mj.mj_resetData(self.model, self.data)
        q0 = np.array(q0, float)
        self.data.qpos[self._qadr] = q0
        self.data.ctrl[self._act] = q0
        mj.mj_forward(self.model, self.data)
        self._pending: tuple | None = None
        self._q_cmd = q0.copy()
        self._hist = [q0.copy(), q0.copy()]   # last two setpoints used (for the feed-forwards)
        self.cycle = 0
        self.held_cycles = 0
        self.overwritten = 0        # setpoints replaced by a newer one before being used
        self._started = False

    def push_setpoint(self, q, stamp: float | None = None, qd=None, qdd=None) -> None:
        """Newest joint setpoint [rad]. ``qd``/``qdd`` optionally give the velocity and
        acceleration feed-forward directly (else: backward differences of the setpoints)."""
        item = (np.array(q, float), stamp, None if qd is None else np.array(qd, float),
                None if qdd is None else np.array(qdd, float))
        with self._lock:
            if self._pending is not None:
                self.overwritten += 1
            self._pending = item

    def step(self) -> SimState:
        mj, m, d, sc = self._mj, self.model, self.data, self.cfg.sim
        with self._lock:
            item, self._pending = self._pending, None
        held = item is None
        if held:
            if self._started:
                self.held_cycles += 1
            q_cmd, stamp, qd_ff, qdd_ff = self._q_cmd, None, _ZERO6, _ZERO6
        else:
            self._started = True
            q_cmd, stamp, qd_given, qdd_given = item
            q1, q2 = self._hist[-1], self._hist[-2]
            qd_ff = (q_cmd - q1) / self.period if qd_given is None else qd_given
            qdd_ff = (q_cmd - 2.0 * q1 + q2) / self.period ** 2 if qdd_given is None else qdd_given
            self._hist = [q1, q_cmd]
            self._q_cmd = q_cmd
        ctrl = q_cmd.copy()
        if sc.velocity_feedforward:
            ctrl += self._kv_over_kp * qd_ff
        if sc.torque_feedforward:
            tau, acc = self._tau, self._acc
            acc[self._vadr] = qdd_ff
            mj.mj_mulM(m, d, tau, acc)      # M(q) incl. armature, at the last computed state
            ctrl += (tau[self._vadr] + self._damp * qd_ff) / self._kp
        d.ctrl[self._act] = ctrl
        mj.mj_step(m, d)
        mj.mj_kinematics(m, d)              # site at the post-step state
        self.cycle += 1
        return SimState(self.cycle, float(d.time), d.qpos[self._qadr].copy(),
                        d.qvel[self._vadr].copy(), d.site_xpos[self._site].copy(), q_cmd.copy(),
                        stamp, held, d.actuator_force[self._act].copy())

    # ------------------------------------------------------------------ helpers
    def pen_site(self, q) -> np.ndarray:
        """MuJoCo's pen-tip site for joint angles ``q`` (kinematics only, state untouched)."""
        d = self._mj.MjData(self.model)
        d.qpos[self._qadr] = q
        self._mj.mj_kinematics(self.model, d)
        return d.site_xpos[self._site].copy()

    def render(self, path: str, width: int = 960, height: int = 720, trail=None) -> bool:
        """PNG of the current state (offscreen GL), with an optional pen ``trail`` (M, 3) drawn
        as thin capsules; False if no GL context can be made."""
        mj = self._mj
        try:
            r = mj.Renderer(self.model, height, width)
            cam = mj.MjvCamera()
            cam.lookat[:] = [0.35, 0.05, 0.15 + self.cfg.placement.plane_origin[2]]  # table
            cam.distance, cam.azimuth, cam.elevation = 1.5, 150.0, -30.0
            r.update_scene(self.data, cam)
            scn = r.scene
            pts = np.asarray(trail if trail is not None else np.empty((0, 3)), float)
            for a, b in zip(pts[:-1], pts[1:]):
                if scn.ngeom >= scn.maxgeom:
                    break
                g = scn.geoms[scn.ngeom]
                mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                                np.eye(3).ravel(), np.array([0.05, 0.05, 0.6, 1.0], np.float32))
                mj.mjv_connector(g, mj.mjtGeom.mjGEOM_CAPSULE, 0.0008, a, b)
                scn.ngeom += 1
            img = r.render()
            r.close()
        except _gl_context_errors(mj):
            return False
        from ..plots import pyplot  # noqa: PLC0415
        pyplot().imsave(path, img)
        return True


def _gl_context_errors(mj) -> tuple[type[BaseException], ...]:
    """What making an offscreen GL context raises when the backend is missing: MuJoCo's
    FatalError (no platform library), PyOpenGL's errors (e.g. OSMesa absent), the backends'
    RuntimeError (no EGL device) and failed library loads."""
    errors: list[type[BaseException]] = [mj.FatalError, RuntimeError, ImportError, OSError]
    try:
        from OpenGL.error import Error as GLError  # noqa: PLC0415
        errors.append(GLError)
    except ImportError:
        pass
    return tuple(errors)


@dataclass(frozen=True)
class TrackingRun:
    t: np.ndarray        # (N,)
    q_cmd: np.ndarray    # (N, 6)
    q: np.ndarray        # (N, 6)
    qd: np.ndarray       # (N, 6)
    pen: np.ndarray      # (N, 3)
    torque: np.ndarray   # (N, 6) actuator torques [N m]
    held_cycles: int
    wall_time_s: float = field(default=0.0)


def run_lockstep(sim: DriveSim, q_plan: np.ndarray, t: np.ndarray | None = None,
                 reset: bool = True, feedforward: str = "backward") -> TrackingRun:
    """One step per setpoint, as fast as possible; starts at rest on the first setpoint.

    ``feedforward``: "backward" (the drive differentiates the setpoints it has received) or
    "central" (the controller sends velocity/acceleration offsets from the known plan).
    """
    q_plan = np.asarray(q_plan, float)
    n = len(q_plan)
    qd_ff = qdd_ff = None
    if feedforward == "central":
        qp = np.vstack([q_plan[:1], q_plan, q_plan[-1:]])
        qd_ff = (qp[2:] - qp[:-2]) / (2 * sim.period)
        qdd_ff = (qp[2:] - 2 * qp[1:-1] + qp[:-2]) / sim.period ** 2
    elif feedforward != "backward":
        raise ValueError(f"feedforward must be 'backward' or 'central', not {feedforward!r}")
    if reset:
        sim.reset(q_plan[0])
    t = np.arange(n) * sim.period if t is None else np.asarray(t, float)
    q, qd, pen, cmd = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 3)), np.empty((n, 6))
    tau = np.empty((n, 6))
    held0 = sim.held_cycles
    t0 = time.perf_counter()
    for k in range(n):
        if qd_ff is None:
            sim.push_setpoint(q_plan[k], float(t[k]))
        else:
            sim.push_setpoint(q_plan[k], float(t[k]), qd_ff[k], qdd_ff[k])
        st = sim.step()
        q[k], qd[k], pen[k], cmd[k], tau[k] = st.q, st.qd, st.pen, st.q_cmd, st.torque
    return TrackingRun(t, cmd, q, qd, pen, tau, sim.held_cycles - held0, time.perf_counter() - t0)
