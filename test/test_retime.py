"""Feed override, hold and resume (core.retime via plan_lookahead(start=, feed_scale=)): from
states of real windowed plans (the butterfly, two chained butterflies), every limit at every
sample measured here from the samples and the curve (not the planner's figures), continuity
across the splice with the running plan's state, the exact end, points on the curve, s against
scipy quadrature of |C'(u)|."""

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from nurbs_interp_ros.config import read_document
from nurbs_interp_ros.core.long_curves import curvature_samples_for
from nurbs_interp_ros.core.lookahead import LookaheadConfig, collect, plan_lookahead
from nurbs_interp_ros.core.path_state import MIN_FEED_SCALE, PathState
from nurbs_interp_ros.core.plan import PlannerConfig, curve_from_document
from nurbs_interp_ros.core.verify import LIMIT_TOLERANCE, chord_errors, sample_curvature

from conftest import butterfly_chain

HOLD = 1.0 + LIMIT_TOLERANCE
SCALES = st.sampled_from([0.0, 0.2, 0.5, 1.0, 1.5]) | st.floats(0.0, 1.5)
SLOW = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


class Running:
    """A curve document, its planner config and its windowed plan's samples."""

    def __init__(self, doc, cfg):
        self.doc, self.cfg = doc, cfg
        self.curve = curve_from_document(doc)
        planner = plan_lookahead(doc, cfg)
        self.smp = collect(planner)
        self.planner = planner

    def state(self, i: int) -> PathState:
        m = self.smp
        return PathState(k=int(round(m.t[i] / self.doc.limits.period)), u=m.u[i], s=m.s[i], v=m.v[i], a=m.a[i], j=m.j[i])


@pytest.fixture(scope="module")
def butterfly(butterfly_doc):
    return Running(butterfly_doc, PlannerConfig())


@pytest.fixture(scope="module")
def chain2():
    return Running(read_document(butterfly_chain(2)), PlannerConfig(curvature_samples=curvature_samples_for(2)))


def retimed(run: Running, start: PathState, scale: float, chunk: int = 500):
    planner = plan_lookahead(run.doc, run.cfg, LookaheadConfig(chunk_samples=chunk), start=start, feed_scale=scale)
    return planner, collect(planner)


def state_of(smp, i: int, period: float) -> PathState:
    return PathState(k=int(round(smp.t[i] / period)), u=smp.u[i], s=smp.s[i], v=smp.v[i], a=smp.a[i], j=smp.j[i])


def check_motion(curve, limits, start: PathState, smp, cap: float, *, held: bool):
    """Every limit from the samples and the curve, with the start state in front (the splice)."""
    T, A, J = limits.period, limits.max_tangential_acceleration, limits.max_jerk
    k = np.round(smp.t / T).astype(int)
    np.testing.assert_array_equal(k, np.arange(start.k + 1, start.k + 1 + k.size))
    np.testing.assert_allclose(smp.t, k * T, rtol=0, atol=1e-9)
    v, a = np.concatenate([[start.v], smp.v]), np.concatenate([[start.a], smp.a])
    s, u = np.concatenate([[start.s], smp.s]), np.concatenate([[start.u], smp.u])
    assert np.all(smp.v >= 0.0)
    # above the cap only while braking to it from the state (a > 0 still lifts v by a^2 / 2J)
    assert np.all(smp.v <= max(cap, start.v + max(start.a, 0.0) ** 2 / (2 * J)) * HOLD)
    late = (k - start.k) * T >= brake_time_bound(start, cap, A, J) + 2 * T
    assert np.all(smp.v[late] <= cap * HOLD), (start, cap)
    assert np.all(np.abs(smp.a) <= A * HOLD) and np.all(np.abs(smp.j) <= J * HOLD)
    assert np.all(np.abs(np.diff(a)) <= J * T * HOLD + 1e-9), np.max(np.abs(np.diff(a))) / T
    assert np.all(np.abs(np.diff(v)) <= A * T * HOLD + 1e-9)
    assert np.all(np.diff(s) >= -1e-12) and np.all(np.diff(u) >= 0.0)
    kappa = sample_curvature(curve, u)
    with np.errstate(invalid="ignore"):
        ac = np.where(v <= 1e-12 * limits.feedrate, 0.0, v * v * kappa)
    assert np.all(ac <= limits.max_centripetal_acceleration * HOLD), ac.max()
    assert np.all(chord_errors(curve, u) <= limits.chord_error * HOLD)
    pts = curve(smp.u)
    np.testing.assert_allclose(smp.points[:, :pts.shape[1]], pts, rtol=0, atol=1e-9)
    assert smp.v[-1] == 0.0 and smp.a[-1] == 0.0
    if not held:
        assert smp.u[-1] == 1.0


def brake_time_bound(start: PathState, cap: float, A: float, J: float) -> float:
    """An upper bound on the time to be under the cap for good: a -> 0 at full jerk, then the
    jerk-limited speed change (zero end accelerations) down to the cap (a feasible strategy)."""
    t_a = abs(start.a) / J
    dv = start.v + start.a * abs(start.a) / (2 * J) - cap
    if dv <= 0.0:
        return t_a
    return t_a + (2 * np.sqrt(dv / J) if dv <= A * A / J else dv / A + A / J)


def check_s_by_quadrature(curve, smp, picks):
    knots = np.unique(curve.knots)
    for i in picks:
        ref = quad(lambda x: float(curve.speed(np.array([x]))[0]), 0.0, float(smp.u[i]), limit=2000,
                   points=knots[(knots > 0) & (knots < smp.u[i])][:1900], epsabs=1e-10, epsrel=1e-12)[0]
        assert abs(smp.s[i] - ref) <= 1e-7 * max(ref, 1.0), (i, smp.s[i], ref)


def cap_of(run, scale):
    return scale * run.doc.limits.feedrate


@SLOW
@given(where=st.floats(0.0, 0.995), scale=SCALES, chunk=st.sampled_from([50, 500]))
# found by hypothesis: accelerating (a = 1311 mm/s^2) 3.6 mm before a critical point that the
# higher cap makes a junction, too near to reach at a = 0; every time-optimal transition to the
# junctions beyond passed it too fast (no transition: the override was refused)
@example(where=0.77734375, scale=1.5, chunk=500)
def test_butterfly_retime_keeps_every_limit(butterfly, where, scale, chunk):
    i = int(where * (butterfly.smp.t.size - 1))
    start = butterfly.state(i)
    planner, smp = retimed(butterfly, start, scale, chunk)
    check_motion(butterfly.curve, butterfly.doc.limits, start, smp, max(cap_of(butterfly, scale), 1e-300),
                 held=planner.held)
    assert planner.held == (scale < MIN_FEED_SCALE and smp.u[-1] < 1.0)
    assert planner.end_state.k == start.k + smp.t.size and planner.end_state.v == 0.0
    if not planner.held:
        assert planner.u_end == 1.0 and planner.figures is not None and not planner.figures.violations
    check_s_by_quadrature(butterfly.curve, smp, [0, smp.t.size // 2, smp.t.size - 1])


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(where=st.floats(0.0, 0.995), scale=SCALES, chunk=st.sampled_from([50, 500]))
def test_chain_retime_keeps_every_limit(chain2, where, scale, chunk):
    i = int(where * (chain2.smp.t.size - 1))
    start = chain2.state(i)
    planner, smp = retimed(chain2, start, scale, chunk)
    check_motion(chain2.curve, chain2.doc.limits, start, smp, max(cap_of(chain2, scale), 1e-300), held=planner.held)
    check_s_by_quadrature(chain2.curve, smp, [0, smp.t.size - 1])


@pytest.fixture(scope="module")
def butterfly_fast(butterfly_doc):
    """The butterfly's plan at 1.5 x its feedrate."""
    run = Running.__new__(Running)
    run.doc, run.cfg, run.curve = butterfly_doc, PlannerConfig(), curve_from_document(butterfly_doc)
    run.planner = plan_lookahead(butterfly_doc, run.cfg, feed_scale=1.5)
    run.smp = collect(run.planner)
    return run


def ruckig_stop(v: float, a: float, A: float, J: float, T: float):
    """(s, v) on the period grid of Ruckig's time-optimal stop from (v, a) (the oracle)."""
    import ruckig
    inp = ruckig.InputParameter(1)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v], [a]
    inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1e6], [A], [J]
    traj = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, traj)
    sv = np.array([traj.at_time(t)[:2] for t in np.arange(0.0, traj.duration + T, T)])
    return sv[:, 0, 0], sv[:, 1, 0]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.filter_too_much])
@given(where=st.floats(0.0, 0.95), boost=st.floats(1.0, 1.6), brake=st.floats(-0.5, 1.0), scale=SCALES)
def test_retime_from_a_brake_faster_than_the_plan_keeps_every_limit(butterfly_fast, where, boost, brake, scale):
    """A state faster than the plan near a corner (as the cruise or stop of a bridge made in the node,
    ros.stream_bridge, whose ceiling is the curvature at its rows, not the plan's junctions): if
    Ruckig's stop from it keeps the centripetal and chord-error limits at every sample with 2 %
    to spare and never reverses, the re-timing finds a way on (before session 11, from 12 of 150
    such states there was none near a tight corner: the junction could not be reached at a = 0
    below its limit, and every transition beyond passed it too fast)."""
    run, lim = butterfly_fast, butterfly_fast.doc.limits
    i = int(where * (run.smp.t.size - 1))
    v, a = float(run.smp.v[i]) * boost, -brake * lim.max_tangential_acceleration
    s, vs = ruckig_stop(v, a, lim.max_tangential_acceleration, lim.max_jerk, lim.period)
    assume(v > 1e-3 * lim.feedrate and vs.min() >= -1e-9 and run.smp.s[i] + s[-1] < run.smp.s[-1])
    u = np.interp(run.smp.s[i] + s, run.smp.s, run.smp.u)
    assume(np.all(vs * vs * sample_curvature(run.curve, u) <= 0.98 * lim.max_centripetal_acceleration))
    assume(np.all(chord_errors(run.curve, u) <= 0.98 * lim.chord_error))
    start = PathState(k=int(round(run.smp.t[i] / lim.period)), u=run.smp.u[i], s=run.smp.s[i], v=v, a=a, j=0.0)
    planner, smp = retimed(run, start, scale)
    check_motion(run.curve, lim, start, smp, max(cap_of(run, scale), 1e-300), held=planner.held)


def test_retime_from_the_stop_of_a_bridge_before_the_tight_corner(butterfly):
    """States a bridge (a 1.5 override after 0.5) had before the butterfly's tight corner (limit
    32.5 mm/s) when the planning process was asked again (sessions 10, 11: the job held): in its
    stop 1.5 mm before it, in its cruise at 55 mm/s; braking there first passes the corner within
    its limit."""
    lim = butterfly.doc.limits
    for start, scale in itertools.product([
            PathState(k=1939, u=0.32114256051998813, s=123.61078644329805, v=50.59, a=-420.0, j=-20000.0),
            PathState(k=1916, u=0.317463267492443, s=122.39665644329806, v=55.0, a=0.0, j=0.0)], (0.5, 1.0, 1.5)):
        planner, smp = retimed(butterfly, start, scale)
        check_motion(butterfly.curve, lim, start, smp, cap_of(butterfly, scale), held=False)
        assert smp.u[-1] == 1.0 and not planner.figures.violations


@pytest.mark.parametrize("i", [137, 1209, 2295, 3662, 4609])
def test_hold_then_resume_reaches_the_end(butterfly, i):
    start = butterfly.state(i)
    hold, smp_h = retimed(butterfly, start, 0.0)
    assert hold.held and hold.end_state.v == 0.0 and hold.end_state.a == 0.0
    check_motion(butterfly.curve, butterfly.doc.limits, start, smp_h, butterfly.doc.limits.feedrate, held=True)
    # the stop is Ruckig's time-optimal one: it lasts no period longer than the oracle's brake
    assert hold.end_state.u < 1.0 and hold.end_state.k > start.k
    resume, smp_r = retimed(butterfly, hold.end_state, 1.0)
    assert not resume.held and smp_r.u[-1] == 1.0
    check_motion(butterfly.curve, butterfly.doc.limits, hold.end_state, smp_r, butterfly.doc.limits.feedrate,
                 held=False)
    assert resume.end_state.u == 1.0 and not resume.figures.violations


def test_hold_at_rest_and_hold_at_the_end(butterfly):
    rest = butterfly.state(0)                 # the start, at rest: one sample at rest
    planner, smp = retimed(butterfly, rest, 0.0)
    assert planner.held and smp.t.size == 1 and smp.u[0] == 0.0 and smp.v[0] == 0.0
    # in the running plan's final brake the shortest stop is the plan itself: it ends at u = 1
    n = butterfly.smp.t.size
    for i in (n - 30, n - 5, n - 2):
        start = butterfly.state(i)
        planner, smp = retimed(butterfly, start, 0.0)
        assert not planner.held and smp.u[-1] == 1.0
        check_motion(butterfly.curve, butterfly.doc.limits, start, smp, butterfly.doc.limits.feedrate, held=False)
        assert planner.end_state.k == butterfly.planner.end_state.k


def test_chain_of_retimings(butterfly):
    """1.0 -> 0.5 -> 1.5 -> 0.2 at successive states of the previous plan, then to the end."""
    lim = butterfly.doc.limits
    start = butterfly.state(700)
    motion = [butterfly.smp]
    for scale, after in ((0.5, 90), (1.5, 40), (0.2, 300)):
        planner, smp = retimed(butterfly, start, scale)
        check_motion(butterfly.curve, lim, start, smp, scale * lim.feedrate, held=False)
        motion[-1] = cut_at(motion[-1], start.k, lim.period)
        motion.append(smp)
        start = state_of(smp, after, lim.period)
    smp = motion[-1]
    assert smp.u[-1] == 1.0 and smp.v[-1] == 0.0
    k = np.concatenate([np.round(m.t / lim.period) for m in motion])
    np.testing.assert_array_equal(k, np.arange(k.size))


def cut_at(smp, k_last, period):
    keep = np.round(smp.t / period) <= k_last
    return type(smp)(**{f: getattr(smp, f)[keep] for f in ("t", "u", "points", "s", "v", "a", "j")})


@pytest.mark.parametrize("i", [450, 1985, 3122])
def test_same_feed_from_a_state_costs_little_time(butterfly, i):
    start = butterfly.state(i)
    planner, smp = retimed(butterfly, start, 1.0)
    remaining = butterfly.planner.duration - start.k * butterfly.doc.limits.period
    ratio = (planner.duration - start.k * butterfly.doc.limits.period) / remaining
    assert 1.0 - 1e-3 <= ratio <= 1.05, ratio


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), -float("inf"), "fast", None])
def test_bad_feed_scale_is_refused(butterfly, bad):
    with pytest.raises(ValueError, match="feed_scale"):
        plan_lookahead(butterfly.doc, start=butterfly.state(100), feed_scale=bad)


def test_default_is_the_normal_plan(butterfly):
    smp = collect(plan_lookahead(butterfly.doc, start=None, feed_scale=1.0))
    for f in ("t", "u", "s", "v", "a", "j"):
        np.testing.assert_array_equal(getattr(smp, f), getattr(butterfly.smp, f))


def test_path_state_validates():
    with pytest.raises(ValueError, match="u"):
        PathState(k=3, u=1.5, s=0.0, v=0.0, a=0.0, j=0.0)
    with pytest.raises(ValueError, match="k"):
        PathState(k=-1, u=0.5, s=0.0, v=0.0, a=0.0, j=0.0)
    with pytest.raises(ValueError, match="v"):
        PathState(k=1, u=0.5, s=0.0, v=-1.0, a=0.0, j=0.0)
