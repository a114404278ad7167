"""A lower feed override made by the node itself (ros.stream_bridge.bridge_in_node), on the
robot pipeline in this process (robot.stream_job + ros.stream_feed.ChunkFeed, no DDS): the
change starts a few setpoints ahead of the reader, is Ruckig's velocity change to the new cap
(computed here, independently), keeps every limit at every row (core.verify's checks, the
joints by divided differences, FK on the curve), and the planning process's re-timing from the
bridge's cruise takes over; if it never comes, the bridge ends at rest and a resume from there
reaches u = 1 exactly. Checked on the rows read, as test_stream_override does (check_rows)."""
import time

import numpy as np
import pytest

from nurbs_interp_ros.core.arclength import ArcLengthTable, u_of_s_near
from nurbs_interp_ros.core.verify import centripetal_acceleration, chord_errors, sample_curvature
from nurbs_interp_ros.robot.ik import PenIk
from nurbs_interp_ros.ros.stream_bridge import HermiteU, _make, bridge_in_node
from nurbs_interp_ros.ros.stream_hold import SetupEstimate, hold_in_node
from test_stream_override import (CFG, TOL, check_rows, job_feed, read_to_end, robot,  # noqa: F401
                                  wait_rows, wait_spliced)

pytestmark = pytest.mark.pinocchio


def read(feed, rows, k, n, pace=0.0):
    for i in range(k, k + n):
        rows.append(feed.get(i))
        if pace:
            time.sleep(pace)
    return k + n


def bridge_at(feed, rows, robot, k: int, scale: float):
    """Read rows up to k (300 more planned), then make the bridge to ``scale``: (k, BridgeStart)."""
    k = read(feed, rows, len(rows), k - len(rows))
    wait_rows(feed, k + 300)
    made = bridge_in_node(feed, PenIk(robot, CFG.ik), robot, CFG, scale, 30)
    assert made is not None
    return k, made[0]


def read_until_spliced(feed, rows, k, gen, limit):
    """Read (at about 1 kHz) until the planning process's generation after ``gen`` is in, then on."""
    while k < limit and not any(g > gen for g in feed.spliced):
        k = read(feed, rows, k, 1, pace=0.001)
    return k


def limits_at_every_row(doc, rows):
    """Centripetal acceleration and chord error at every row (tangential ones: check_rows)."""
    f = np.array([r[3] for r in rows])
    sc, lim = doc.length_scale_to_m, doc.limits
    from nurbs_interp_ros.core.plan import curve_from_document
    curve = curve_from_document(doc)
    u, v = f[:, 0], f[:, 2] / sc
    assert np.all(centripetal_acceleration(v, sample_curvature(curve, u), lim.feedrate)
                  <= lim.max_centripetal_acceleration * TOL)
    assert np.all(chord_errors(curve, u) <= lim.chord_error * TOL)
    return f


def resume_to_the_end(doc, robot, feed, rows, k: int, scale: float):
    """Resume a held feed after row k at ``scale``, read to the end; check_rows and every limit
    at every row: (u, s, v)."""
    assert feed.retime(k + 20, scale) == k + 20
    wait_spliced(feed)
    read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    out = check_rows(doc, robot, rows, [max(1.0, scale)])
    limits_at_every_row(doc, rows)
    return out


def ruckig_change(s0, v0, a0, v1, lim, n):
    """Ruckig's velocity change from (s0, v0, a0) to v1 lasting n periods: s at 1 .. n periods."""
    from ruckig import ControlInterface, InputParameter, Ruckig, Trajectory
    inp = InputParameter(1)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = [s0], [v0], [a0]
    inp.target_velocity, inp.target_acceleration = [v1], [0.0]
    inp.max_velocity, inp.max_acceleration = [10 * lim.feedrate], [lim.max_tangential_acceleration]
    inp.max_jerk, inp.minimum_duration = [lim.max_jerk], n * lim.period
    traj = Trajectory(1)
    Ruckig(1).calculate(inp, traj)
    assert traj.duration == pytest.approx(n * lim.period, rel=1e-9)
    return np.array([traj.at_time(k * lim.period)[0][0] for k in range(1, n + 1)])


def first_process_rows(feed, b):
    """The first curve setpoint of the planning process's rows after the bridge (its re-timing
    from the ask, or asked again later)."""
    later = [feed.spliced[g] for g in feed.spliced if g > b.gen]
    assert later, f"the planning process's rows never came after the bridge ({feed.spliced}, {feed.trouble})"
    first = min(later)
    assert first >= b.ask_index + 1
    return first


def check_change(rows, b, lim, sc, first):
    """The bridge's rows up to the process's: Ruckig's velocity change from the state it departs
    from (computed here); returns how many of its rows were streamed."""
    f = np.array([r[3] for r in rows])
    s, v, a = f[:, 1], f[:, 2], f[:, 3]
    depart, n = b.index - 1 + b.kept, b.setpoints
    m = min(n, first - 1 - depart)
    want = ruckig_change(s[depart] / sc, v[depart] / sc, a[depart] / sc, b.v_to, lim, n)[:m]
    assert np.allclose(s[depart + 1:depart + 1 + m] / sc, want, rtol=0, atol=1e-9)
    return m


def test_a_lower_override_is_made_in_the_node_at_once_and_the_process_takes_over(robot, butterfly_doc):
    rows = []
    lim, sc = butterfly_doc.limits, butterfly_doc.length_scale_to_m
    with job_feed(robot, butterfly_doc) as (job, feed):
        k, b = bridge_at(feed, rows, robot, 800, 0.5)
        assert b.index == 800 + SetupEstimate().lead() and b.ask_index > b.index
        assert b.v_to == 0.5 * lim.feedrate
        k = read_until_spliced(feed, rows, k, b.gen, b.index + b.rows)
        first = first_process_rows(feed, b)
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.0])        # joints, path, exact end
    limits_at_every_row(butterfly_doc, rows)
    assert check_change(rows, b, lim, sc, first) >= 10
    assert v[b.index - 1] > 0.5 * lim.feedrate * sc and np.all(np.diff(v[b.index - 1:first]) <= 1e-12)
    assert np.all(v[first + 300:] <= 0.5 * lim.feedrate * sc * TOL)   # the cap (after the process's transition)


def test_the_bridge_keeps_the_plans_own_rows_where_it_is_below_the_new_cap(robot, butterfly_doc):
    """Where the plan brakes below the new cap (towards a slow junction) the bridge keeps its rows
    and starts the change only where the plan would go over the cap again."""
    rows = []
    with job_feed(robot, butterfly_doc) as (job, feed):
        k = read(feed, rows, 0, 1500)
        wait_rows(feed, 1800)
        plan = [feed._row(i)[3].copy() for i in range(1500, 1700)]     # (the plan brakes to ~32 mm/s)
        k, b = bridge_at(feed, rows, robot, 1500, 0.5)
        k = read_until_spliced(feed, rows, k, b.gen, b.index + b.rows)
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    check_rows(butterfly_doc, robot, rows, [1.0])
    limits_at_every_row(butterfly_doc, rows)
    assert b.kept >= 5
    same = [np.allclose(plan[b.index - 1500 + i][:4], rows[b.index + i][3][:4], rtol=1e-12, atol=1e-15)
            for i in range(b.kept + b.setpoints)]   # u, s, v, a (j: the plan's own, here a's differences)
    assert all(same[:b.kept]) and not all(same)     # the plan's rows, then the change


def test_without_the_planning_processs_answer_the_bridge_ends_at_rest_and_resumes_to_the_exact_end(
        robot, butterfly_doc):
    rows, asked = [], []
    lim, sc = butterfly_doc.limits, butterfly_doc.length_scale_to_m
    with job_feed(robot, butterfly_doc) as (job, feed):
        real = job.retime
        job.retime = lambda *a, **kw: asked.append((a, kw))          # the process never answers
        k, b = bridge_at(feed, rows, robot, 1200, 0.4)
        while not (feed.held and k > feed.held_index + 50):
            k = read(feed, rows, k, 1)
        assert len(asked) == 1
        (i, scale, gen, state, before), _ = asked[0]
        assert i == b.ask_index and scale == 0.4 and gen == b.gen + 1
        assert np.allclose(state, rows[i][3] / [1, sc, sc, sc, sc], rtol=1e-12, atol=0)   # the bridge's row there
        assert np.array_equal(before[1], rows[i][0]) and np.array_equal(before[0], rows[i - 1][0])
        held = feed.held_index
        assert held == b.index + b.rows - 1
        job.retime = real
        u, s, v = resume_to_the_end(butterfly_doc, robot, feed, rows, k, 0.4)
    assert v[held] == 0.0 and np.ptp(s[held:held + 50]) == 0.0       # at rest, held
    assert np.all(v[b.index + b.setpoints:] <= 0.4 * lim.feedrate * sc * TOL)


def test_a_hold_during_the_bridge_replaces_it(robot, butterfly_doc):
    """A feed hold made while the bridge's thread is still solving its rows: the bridge stops at
    its next batch (its generation is no longer streamed), the hold's stop goes on from the
    bridge's rows, and a resume reaches the end."""
    rows = []
    with job_feed(robot, butterfly_doc) as (job, feed):
        real, asked = job.retime, []
        job.retime = lambda *a, **kw: asked.append(a)            # (held back: the bridge streams on)
        k, b = bridge_at(feed, rows, robot, 900, 0.6)
        k = read(feed, rows, k, 20, pace=0.001)
        assert feed.streamed_gen == b.gen                        # the hold comes during the bridge
        h = hold_in_node(feed, PenIk(robot, CFG.ik), robot, CFG)
        assert h is not None and h.gen > b.gen
        job.retime = real
        while not (feed.held and k > feed.held_index + 20):
            k = read(feed, rows, k, 1)
        assert feed.retime(k + 20, 1.0) == k + 20
        wait_spliced(feed)
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    check_rows(butterfly_doc, robot, rows, [1.0])
    limits_at_every_row(butterfly_doc, rows)


def test_no_bridge_where_the_plan_goes_slower_than_the_cap_or_the_rows_are_too_few(robot, butterfly_doc):
    """The bridge is made only below the running plan, within its rows: rows that slow to below
    the cap just after (a junction the plan brakes for) or too few rows ahead give None."""
    with job_feed(robot, butterfly_doc) as (job, feed):
        read(feed, [], 0, 800)
        wait_rows(feed, 1200)
        i0, _, (q1, f1), _, ahead = feed.peek(8)
        assert _make(feed, None, robot, CFG, 0.5, i0, f1, q1, ahead, 22) is not None
        few = [(k0, r[:i0 + 60 - k0], q[:i0 + 60 - k0]) for k0, r, q in ahead if k0 < i0 + 60]
        assert _make(feed, None, robot, CFG, 0.5, i0, f1, q1, few, 22) is None
        slow = []
        for k0, r, q in ahead:                     # the plan at 30 % of its speed from i0 + 80 on
            r = r.copy()
            r[max(i0 + 80 - k0, 0):, 2] *= 0.3
            slow.append((k0, r, q))
        assert _make(feed, None, robot, CFG, 0.5, i0, f1, q1, slow, 22) is None


def test_u_of_s_between_the_plans_rows_matches_newton_on_the_arc_length(butterfly_doc, robot):
    """HermiteU against core.arclength.u_of_s_near (Newton on the Gauss-Legendre arc length from
    the row before): the arc length at the interpolated u is within 1e-9 of the document unit."""
    from nurbs_interp_ros.core.plan import curve_from_document
    curve = curve_from_document(butterfly_doc)
    with job_feed(robot, butterfly_doc) as (job, feed):
        read(feed, [], 0, 500)
        wait_rows(feed, 1500)
        _, _, _, _, ahead = feed.peek(8)
    rows = np.concatenate([r for _, r, _ in ahead])
    sc = butterfly_doc.length_scale_to_m
    u, s = rows[:, 0], rows[:, 1] / sc
    h = HermiteU(curve, u, s)
    rng = np.random.default_rng(7)
    q = np.sort(rng.uniform(s[0], s[-1], 2000))
    j = np.searchsorted(s, q, side="right") - 1
    exact = u_of_s_near(curve, u[j], s[j], q, 1e-13)
    got = h.u_of_s(q)
    table = ArcLengthTable(curve, interval=(float(u[0]), float(u[-1])))
    err = np.abs(table.length_between(np.full(q.size, u[0]), got) - (q - s[0]))
    assert np.max(err) < 1e-9 and np.max(np.abs(got - exact)) < 1e-9


def test_a_higher_override_is_made_in_the_node_below_what_the_curvature_allows(robot, butterfly_doc):
    """Faster: the change goes up (to the new cap, or part of the way where a stop from the cap
    would not fit before the curvature ahead) and the planning process's re-timing from the
    bridge's cruise goes on to the cap; every limit at every row, the exact end."""
    rows = []
    lim, sc = butterfly_doc.limits, butterfly_doc.length_scale_to_m
    with job_feed(robot, butterfly_doc) as (job, feed):
        k, b = bridge_at(feed, rows, robot, 800, 1.5)
        k = read_until_spliced(feed, rows, k, b.gen, b.index + b.rows)
        first = first_process_rows(feed, b)
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.5])
    limits_at_every_row(butterfly_doc, rows)
    depart = b.index - 1 + b.kept
    assert v[depart] / sc < b.v_to <= 1.5 * lim.feedrate                    # faster, at most the cap
    assert check_change(rows, b, lim, sc, first) >= 10


def test_a_higher_override_before_a_tight_corner_gets_no_bridge_and_retimes_from_a_small_one(
        robot, butterfly_doc, monkeypatch):
    """At 0.5 (50 mm/s) a corner about 10 mm ahead allows 9 mm/s: a change to 1.5 (150 mm/s), or
    half of it, leaves no room for the cruise and a stop before it - no bridge (the planning
    process re-times); a twentieth of it (55 mm/s) would fit. Made with that part, the planning
    process can re-time from every row of the bridge, its short cruise and its stop before the
    corner included (session 10: from some of them core.retime found no transition, and the job
    held); then on to the exact end."""
    from nurbs_interp_ros.ros import stream_bridge
    from test_retime import check_motion

    from nurbs_interp_ros.config import planner_config
    from nurbs_interp_ros.core.lookahead import LookaheadConfig, collect, plan_lookahead
    from nurbs_interp_ros.core.path_state import PathState
    from nurbs_interp_ros.core.plan import curve_from_document
    from nurbs_interp_ros.ros.stream_bridge import HIGHER_PARTS
    rows, asked = [], []
    lim, sc = butterfly_doc.limits, butterfly_doc.length_scale_to_m
    with job_feed(robot, butterfly_doc) as (job, feed):
        k, b0 = bridge_at(feed, rows, robot, 816, 0.5)
        k = read_until_spliced(feed, rows, k, b0.gen, 1800)
        k = read(feed, rows, k, 1825 - k)
        wait_rows(feed, k + 300)
        i0, _, (q1, f1), _, ahead = feed.peek(13)
        assert feed.scale_streamed == 0.5 and HIGHER_PARTS == (1.0, 0.5)
        assert _make(feed, None, robot, CFG, 1.5, i0, f1, q1, ahead, 30) is None
        for part, fits in ((1.0, False), (0.5, False), (0.05, True)):
            v_to = 0.5 * lim.feedrate + part * lim.feedrate
            assert (_make_at_speed(feed, robot, i0, f1, q1, ahead, v_to) is not None) == fits, part
        monkeypatch.setattr(stream_bridge, "HIGHER_PARTS", (1.0, 0.5, 0.05))
        real = job.retime
        job.retime = lambda *a, **kw: asked.append(a)          # the process does not answer
        k, b = bridge_at(feed, rows, robot, k, 1.5)
        assert b.v_to == pytest.approx(0.55 * lim.feedrate)
        while not (feed.held and k > feed.held_index + 5):
            k = read(feed, rows, k, 1)
        assert [a[0] for a in asked] == [b.ask_index]
        curve, cfg = curve_from_document(butterfly_doc), planner_config()
        for i in range(b.ask_index, feed.held_index, 4):
            u, s, v, a, j = rows[i][3] / [1, sc, sc, sc, sc]
            start = PathState(k=i, u=u, s=s, v=max(v, 0.0), a=a, j=j)
            planner = plan_lookahead(butterfly_doc, cfg, LookaheadConfig(chunk_samples=500), start=start, feed_scale=1.5)
            check_motion(curve, lim, start, collect(planner), 1.5 * lim.feedrate, held=False)
        job.retime = real
        resume_to_the_end(butterfly_doc, robot, feed, rows, k, 1.5)


def _make_at_speed(feed, robot, i0, f1, q1, ahead, v_to):
    """stream_bridge._make_at towards v_to below the curvature's speed (as _make tries a part)."""
    from nurbs_interp_ros.ros.stream_bridge import _curvature_speed, _make_at, _plan_rows
    job = feed.job
    keep, old = _plan_rows(job, i0, ahead)
    ceiling = _curvature_speed(job.plan.curve, old[:, 0], job.doc.limits)
    return _make_at(job, None, robot, CFG, i0, f1, q1, keep, old, v_to, ceiling, 30, 5)


def test_no_bridge_where_the_joints_would_not_follow(robot, butterfly_doc):
    """The joints' velocity and acceleration along the bridge are predicted from the plan's own
    joints before the take-over: where they would pass the limits (here a tenth of the
    configured acceleration), no bridge is made - the planning process re-times, and caps an
    override above 1 - instead of a job failed by the bridge's own check."""
    with job_feed(robot, butterfly_doc) as (job, feed):
        read(feed, [], 0, 800)
        wait_rows(feed, 1200)
        i0, _, (q1, f1), _, ahead = feed.peek(8)
        assert _make(feed, None, robot, CFG, 1.5, i0, f1, q1, ahead, 22) is not None
        tight = CFG.replace(limits={"acceleration": [0.1 * x for x in CFG.limits.acceleration]})
        assert _make(feed, None, robot, tight, 1.5, i0, f1, q1, ahead, 22) is None
        assert _make(feed, None, robot, tight, 0.5, i0, f1, q1, ahead, 22) is None


def test_a_re_timing_after_the_bridges_take_over_is_not_undone_by_the_bridges_own_ask(robot, butterfly_doc):
    """A change through the planning process right after a bridge (as FeedControl asks when no
    second bridge fits): the bridge's thread does not ask over it, the job follows the later one."""
    rows = []
    lim, sc = butterfly_doc.limits, butterfly_doc.length_scale_to_m
    with job_feed(robot, butterfly_doc) as (job, feed):
        k, b = bridge_at(feed, rows, robot, 800, 0.5)
        assert feed.retime(k + 60, 0.7) == k + 60   # (beyond the bridge's rows yet: it waits for them)
        k = read_until_spliced(feed, rows, k, b.gen, k + 2000)
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    assert feed.bridge_asks == set() and feed.scale_streamed == 0.7
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.0])
    limits_at_every_row(butterfly_doc, rows)
    first = min(feed.spliced[g] for g in feed.spliced if g > b.gen)
    assert np.all(v[first + 300:] <= 0.7 * lim.feedrate * sc * TOL) and np.max(v[first + 300:]) > 0.5 * lim.feedrate * sc


def test_a_re_timing_that_comes_after_the_bridge_came_to_rest_leaves_it_held(robot, butterfly_doc):
    """The planning process's answer to the bridge's ask comes only after the stream reached the
    bridge's stop: the job stays held there (no re-timing from rest that would restart it by
    itself); a resume then goes on to the exact end."""
    rows, asked = [], []
    with job_feed(robot, butterfly_doc) as (job, feed):
        real = job.retime
        job.retime = lambda *a, **kw: asked.append((a, kw))
        k, b = bridge_at(feed, rows, robot, 1200, 0.4)
        while not (feed.held and k > feed.held_index + 20):
            k = read(feed, rows, k, 1)
        job.retime = real
        a, kw = asked[0]
        real(*a, **kw)                                 # the late answer
        wait_spliced(feed)
        k = read(feed, rows, k, 300)
        assert feed.held and feed.streamed_gen == b.gen and feed._pending is None
        u, s, v = resume_to_the_end(butterfly_doc, robot, feed, rows, k, 0.4)
    assert np.count_nonzero((v == 0.0) & (u > 0.0) & (u < 1.0)) >= 300
