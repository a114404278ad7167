"""IK and the plan check ahead of the stream (JointStream) against the whole-plan path
(PenIk.solve_path + check_plan on the same samples): the same joints bit for bit, the same
figures, the same rejection (index, time, joint, reason), found at least ``horizon`` setpoints
ahead of everything handed on, and before anything is handed on when it lies in the first
chunk plus the horizon."""
import numpy as np
import pytest

from nurbs_interp_ros.core.lookahead import LookaheadConfig, collect, plan_lookahead
from nurbs_interp_ros.robot.curve import to_base
from nurbs_interp_ros.robot.ik import PenIk, PlanRejected, check_plan
from nurbs_interp_ros.robot.model import RobotModel, pen_down_rotation
from nurbs_interp_ros.robot.stream_ik import JointStream, stop_horizon
from nurbs_interp_ros.robot.synthetic import circle_document, line_document

CHUNK, HORIZON = 300, 400


@pytest.fixture(scope="module")
def robot(robot_cfg):
    return RobotModel(robot_cfg.model)


@pytest.fixture(scope="module")
def circle_chunks():
    doc = circle_document((530.0, 35.0), 25.0)
    return doc, list(plan_lookahead(doc, lookahead=LookaheadConfig(chunk_samples=CHUNK)))


def stream(doc, chunks, robot, cfg, horizon=HORIZON):
    return JointStream(chunks, PenIk(robot, cfg.ik), pen_down_rotation(cfg.placement), robot, cfg.limits,
                       doc.limits.period, doc.length_scale_to_m, cfg.placement, horizon)


def whole(doc, chunks, robot, cfg):
    smp = collect(chunks)
    targets = to_base(smp.points, doc.length_scale_to_m, cfg.placement)
    return PenIk(robot, cfg.ik).solve_path(targets, pen_down_rotation(cfg.placement), smp.t)


def run(js):
    """Drain the stream; returns (chunks handed on, the rejection or None)."""
    out = []
    try:
        for c in js:
            out.append(c)
    except PlanRejected as exc:
        return out, exc
    return out, None


def test_stream_equals_the_whole_plan_path(robot, robot_cfg, circle_chunks):
    doc, chunks = circle_chunks
    js = stream(doc, chunks, robot, robot_cfg)
    out, exc = run(js)
    assert exc is None
    ref = whole(doc, chunks, robot, robot_cfg)
    q = np.concatenate([c.q for c in out])
    assert np.array_equal(q, ref.q)
    assert [c.k0 for c in out] == [c.k0 for c in chunks] and out[-1].last
    figures = check_plan(ref, robot, robot_cfg.limits, doc.limits.period)
    for key, value in figures.items():
        np.testing.assert_allclose(js.checks[key], value, rtol=1e-12, atol=0, err_msg=key)
    assert js.min_ahead >= HORIZON


def test_the_distance_horizon_covers_a_path_stop(robot, robot_cfg, butterfly_chunks):
    doc, chunks = butterfly_chunks
    h = stop_horizon(doc.limits)
    assert h.stop_time >= 2.0 * (doc.limits.feedrate / doc.limits.max_jerk) ** 0.5    # the stop from V at a = 0
    js = JointStream(chunks, PenIk(robot, robot_cfg.ik), pen_down_rotation(robot_cfg.placement), robot,
                     robot_cfg.limits, doc.limits.period, doc.length_scale_to_m, robot_cfg.placement,
                     h.setpoints, horizon_distance=h.distance)
    out, exc = run(js)
    assert exc is None and sum(len(c) for c in out) == sum(len(c) for c in chunks)
    assert js.min_ahead >= h.setpoints and js.min_ahead_distance >= h.distance


def _ruckig_stop(v, a, a_max, j_max):
    """Duration and length of the time-optimal stop to rest from (v, a) (Ruckig, velocity
    interface), computed here on its own."""
    import ruckig
    inp = ruckig.InputParameter(1)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [float(v)], [float(a)]
    inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1e6], [a_max], [j_max]
    traj = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, traj)
    return traj.duration, traj.at_time(traj.duration)[0][0]


def test_each_chunk_waits_for_its_own_stop_plus_the_margin(robot, robot_cfg, butterfly_chunks):
    """own_stop: a chunk is handed on once the check covers the path stop from its own last
    sample (Ruckig, computed here) plus the margin; seen from outside, by how far the stream had
    pulled its source when it handed each chunk on. The joints are those of the stream without
    it; the first chunk (from rest, slow at its end) needs far less than the horizon's bound."""
    doc = butterfly_chunks[0]
    chunks = list(plan_lookahead(doc, lookahead=LookaheadConfig(chunk_samples=100, first_chunk_samples=100)))
    lim, h, margin = doc.limits, stop_horizon(doc.limits), 250
    total = sum(len(c) for c in chunks)
    s_all = np.concatenate([c.s for c in chunks])

    def make(own_stop, source):
        return JointStream(source, PenIk(robot, robot_cfg.ik), pen_down_rotation(robot_cfg.placement), robot,
                           robot_cfg.limits, lim.period, doc.length_scale_to_m, robot_cfg.placement,
                           h.setpoints, horizon_distance=h.distance, own_stop=own_stop)
    pulled = [0]

    def source():
        for c in chunks:
            pulled[0] += len(c)
            yield c
    out, at_release = [], []
    for c in make((lim.max_tangential_acceleration, lim.max_jerk, margin), source()):
        out.append(c)
        at_release.append(pulled[0])
    ref, ref_exc = run(make(None, iter(chunks)))
    assert ref_exc is None
    assert np.array_equal(np.concatenate([c.q for c in out]), np.concatenate([c.q for c in ref]))
    ahead_first = None
    for c, n_pulled in zip(out, at_release):
        if n_pulled == total:
            break                                    # the source's end: the rest goes out at once
        checked = n_pulled - 1                       # each checked setpoint needs its successor
        end = c.k0 + len(c)
        duration, length = _ruckig_stop(c.samples.v[-1], c.samples.a[-1], lim.max_tangential_acceleration,
                                        lim.max_jerk)
        assert checked - end >= int(np.ceil(duration / lim.period)) + margin, (c.k0, checked, end, duration)
        assert s_all[checked - 1] - c.samples.s[-1] >= length, (c.k0, length)
        ahead_first = checked - end if ahead_first is None else ahead_first
    assert 0 < out[0].samples.v[-1] < lim.feedrate
    assert ahead_first is not None and ahead_first < h.setpoints    # what it saves before motion


def _late_position_limit(q, after):
    """A tighter position limit first crossed after setpoint ``after`` (some joint, some side)."""
    for j in range(6):
        for side in ("upper", "lower"):
            head = q[:after, j].max() if side == "upper" else q[:after, j].min()
            bound = head + 1e-9 if side == "upper" else head - 1e-9
            if (q[:, j] > bound).any() if side == "upper" else (q[:, j] < bound).any():
                limits = [7.0] * 6 if side == "upper" else [-7.0] * 6
                limits[j] = bound
                return {f"position_{side}": limits}
    raise AssertionError("no joint leaves its early range")


def _same_rejection(exc, ref_exc):
    assert (exc.index, exc.joint, exc.reason) == (ref_exc.index, ref_exc.joint, ref_exc.reason)
    assert exc.time == pytest.approx(ref_exc.time) and exc.value == pytest.approx(ref_exc.value)


def _room_for_a_stop(out, exc):
    handed = sum(len(c) for c in out)
    assert handed <= exc.index - HORIZON or handed == 0
    if exc.index < CHUNK + HORIZON:
        assert handed == 0                 # seen before the first chunk: rejected before motion


@pytest.fixture(scope="module")
def butterfly_chunks(butterfly_doc):
    return butterfly_doc, list(plan_lookahead(butterfly_doc, lookahead=LookaheadConfig(chunk_samples=CHUNK)))


@pytest.mark.parametrize("limit", ["position", "acceleration", "velocity"])
def test_a_problem_ahead_is_found_where_the_whole_check_finds_it(robot, robot_cfg, butterfly_chunks, limit):
    doc, chunks = butterfly_chunks
    ref = whole(doc, chunks, robot, robot_cfg)
    cfg = {"position": robot_cfg.replace(limits=_late_position_limit(ref.q, 3 * CHUNK + HORIZON)),
           "acceleration": robot_cfg.replace(limits={"acceleration": [0.5] * 6}),
           "velocity": robot_cfg.replace(limits={"velocity_scale": 0.01})}[limit]
    with pytest.raises(PlanRejected) as ei:
        check_plan(ref, robot, cfg.limits, doc.limits.period)
    out, exc = run(stream(doc, chunks, robot, cfg))
    assert exc is not None
    _same_rejection(exc, ei.value)
    _room_for_a_stop(out, exc)
    if limit == "position":
        assert exc.index > CHUNK + HORIZON and len(out) > 0     # found ahead, after motion began


def test_leaving_the_workspace_is_found_ahead(robot, robot_cfg):
    doc = line_document((500.0, 30.0), (1300.0, 30.0))
    chunks = list(plan_lookahead(doc, lookahead=LookaheadConfig(chunk_samples=CHUNK)))
    smp = collect(chunks)
    targets = to_base(smp.points, doc.length_scale_to_m, robot_cfg.placement)
    with pytest.raises(PlanRejected) as ei:
        ref = PenIk(robot, robot_cfg.ik).solve_path(targets, pen_down_rotation(robot_cfg.placement), smp.t)
        check_plan(ref, robot, robot_cfg.limits, doc.limits.period)
    out, exc = run(stream(doc, chunks, robot, robot_cfg))
    assert exc is not None
    ref_exc = ei.value
    if ref_exc.partial is not None:        # unreachable: an earlier violation on the way wins
        try:
            check_plan(ref_exc.partial, robot, robot_cfg.limits, doc.limits.period, rest_end=False)
        except PlanRejected as earlier:
            ref_exc = earlier
    _same_rejection(exc, ref_exc)
    _room_for_a_stop(out, exc)


def test_horizon_must_be_positive(robot, robot_cfg, circle_chunks):
    doc, chunks = circle_chunks
    with pytest.raises(ValueError, match="horizon"):
        stream(doc, chunks, robot, robot_cfg, horizon=0)


def test_stop_horizon_bounds_ruckig_path_stops_from_planned_states(butterfly_chunks):
    """Oracle: Ruckig's time-optimal velocity-control stop (as the node's path stop) from every
    50th planned state of the butterfly takes no longer and goes no farther than the bound."""
    from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory
    doc, chunks = butterfly_chunks
    lim, h = doc.limits, stop_horizon(doc.limits, margin_s=0.0)
    smp = collect(chunks)
    otg, traj, inp = Ruckig(1), Trajectory(1), InputParameter(1)
    inp.control_interface = ControlInterface.Velocity
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [lim.feedrate], [lim.max_tangential_acceleration], [lim.max_jerk]
    inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
    worst_t = worst_d = 0.0
    for k in range(0, smp.t.size, 50):
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [smp.v[k]], [smp.a[k]]
        assert otg.calculate(inp, traj) in (Result.Working, Result.Finished)
        worst_t = max(worst_t, traj.duration)
        worst_d = max(worst_d, traj.at_time(traj.duration)[0][0])
    assert worst_t <= h.stop_time and worst_d <= h.distance
    assert worst_t >= 0.5 * h.stop_time            # the bound is not vacuous
