"""Windowed planning against whole-job planning: the same junction speeds and motion duration,
every limit at every sample, the exact end on the period grid, a look-ahead that does not grow
with the job; on the butterfly, chained butterflies, lines, polylines and random long curves."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from nurbs_interp_ros.core.arclength import ArcLengthTable
from nurbs_interp_ros.core.curve_pieces import CurveCursor, PieceChain
from nurbs_interp_ros.config import read_document
from nurbs_interp_ros.core.lookahead import LookaheadConfig, collect, plan_lookahead
from nurbs_interp_ros.core.plan import PlannerConfig, PlanningError, curve_from_document, plan_curve
from nurbs_interp_ros.core.segmentation import segment_curve
from nurbs_interp_ros.core.verify import LIMIT_TOLERANCE, chord_errors, sample_curvature
from nurbs_interp_ros.core.long_curves import curvature_samples_for, random_spiral

from conftest import butterfly_chain

HOLD = 1.0 + LIMIT_TOLERANCE


def windowed(doc, cfg=None, la=None):
    planner = plan_lookahead(doc, cfg, la)
    chunks = list(planner)
    return planner, chunks, collect(chunks)


def assert_limits_and_end(planner, smp):
    """Every limit recomputed from the samples (not from the planner's figures), the exact end."""
    lim, curve = planner.limits, planner.curve
    assert np.all(smp.v <= lim.feedrate * HOLD) and np.all(smp.v >= -1e-12)
    assert np.all(np.abs(smp.a) <= lim.max_tangential_acceleration * HOLD)
    assert np.all(np.abs(smp.j) <= lim.max_jerk * HOLD)
    kappa = sample_curvature(curve, smp.u)
    with np.errstate(invalid="ignore"):
        ac = np.where(smp.v <= 1e-12 * lim.feedrate, 0.0, smp.v ** 2 * kappa)
    assert np.all(ac <= lim.max_centripetal_acceleration * HOLD), ac.max()
    assert np.all(chord_errors(curve, smp.u) <= lim.chord_error * HOLD)
    assert smp.u[0] == 0.0 and smp.s[0] == 0.0 and smp.v[0] == 0.0
    assert smp.u[-1] == 1.0 and smp.v[-1] == 0.0 and smp.a[-1] == 0.0
    assert np.linalg.norm(smp.points[-1, :curve.dim] - curve(np.array([1.0]))[0]) <= 1e-9
    k = np.round(smp.t / lim.period)
    assert np.array_equal(k, np.arange(k.size)) and np.allclose(smp.t, k * lim.period, atol=1e-12, rtol=0)
    assert np.all(np.diff(smp.u) >= 0)
    assert not planner.figures.violations


def assert_same_junctions(planner, plan, rtol=1e-12):
    ours = [j for j in planner.junctions if j.reason != "split"]
    assert [j.reason for j in ours] == [j.reason for j in plan.junctions]
    np.testing.assert_array_equal([j.u for j in ours], [j.u for j in plan.junctions])
    np.testing.assert_allclose([j.speed for j in ours], [j.speed for j in plan.junctions], rtol=rtol, atol=1e-12)
    for j in planner.junctions:
        if j.reason == "split":
            assert j.speed == planner.limits.feedrate


@pytest.fixture(scope="module")
def butterfly_windowed(butterfly_doc):
    return windowed(butterfly_doc)


def test_butterfly_windowed_equals_whole_job(butterfly_windowed, corrected_plan):
    planner, chunks, smp = butterfly_windowed
    assert_same_junctions(planner, corrected_plan)
    assert smp.t.size == corrected_plan.samples.t.size          # traversal time ratio exactly 1
    assert planner.duration == corrected_plan.duration
    assert_limits_and_end(planner, smp)
    assert planner.figures.feed_fluctuation_max <= 1e-9
    assert abs(planner.total_length - corrected_plan.total_length) <= 1e-10
    tab = ArcLengthTable(planner.curve)
    assert np.abs(tab.s_of_u(smp.u) - smp.s).max() <= 1e-10
    # the same motion up to the whole-job plan's stretch of < one period over the job
    lam = corrected_plan.time_scale
    t_whole = corrected_plan.samples.t / lam
    s_at = np.interp(t_whole, smp.t, smp.s)
    assert np.abs(s_at - corrected_plan.samples.s).max() <= planner.limits.feedrate * planner.limits.period * 0.05


def test_chunks_are_fixed_size_consecutive_and_only_the_last_is_short(butterfly_windowed):
    planner, chunks, smp = butterfly_windowed
    size = LookaheadConfig().chunk_samples
    assert all(len(c) == size for c in chunks[:-1]) and 0 < len(chunks[-1]) <= size
    assert [c.last for c in chunks] == [False] * (len(chunks) - 1) + [True]
    assert [c.k0 for c in chunks] == list(range(0, smp.t.size, size))
    assert chunks[0].points.shape[1] == 3


def test_chained_butterflies_equal_whole_job_and_the_window_does_not_grow_with_the_job():
    stats = {}
    for copies in (2, 6):           # the same butterfly traced 2 and 6 times
        doc = read_document(butterfly_chain(copies, scale_amplitude=0.0))
        cfg = PlannerConfig(curvature_samples=curvature_samples_for(copies))
        plan = plan_curve(doc, cfg)
        planner, chunks, smp = windowed(doc, cfg)
        assert not any(j.reason.startswith("added") for j in plan.junctions)
        assert_same_junctions(planner, plan, rtol=1e-11)
        assert smp.t.size == plan.samples.t.size
        assert_limits_and_end(planner, smp)
        assert planner.figures.feed_fluctuation_max <= 1e-8
        stats[copies] = planner.stats
    short, long_ = stats[2], stats[6]
    assert long_.max_lookahead_length <= 1.05 * short.max_lookahead_length
    assert long_.max_window_samples <= 1.05 * short.max_window_samples
    assert long_.max_pieces_held <= short.max_pieces_held + 1


def test_critical_points_piece_by_piece_are_whole_job_segmentations(butterfly_doc):
    for doc, n in ((butterfly_doc, 100_001), (read_document(butterfly_chain(3)), curvature_samples_for(3))):
        curve = curve_from_document(doc)
        seg = segment_curve(curve, doc.limits, 0.25, n)
        for target in (3.0, 40.0, 500.0):
            cursor, chain = CurveCursor(curve, doc.limits, 0.25, n, target), PieceChain()
            while not cursor.done:
                chain.append(cursor.next_piece())
            u = np.concatenate([p.critical_u for p in chain.pieces])
            vr = np.concatenate([p.critical_speed for p in chain.pieces])
            assert u.size == seg.critical_u.size
            np.testing.assert_allclose(u, seg.critical_u, rtol=0, atol=1e-14)
            np.testing.assert_allclose(vr, seg.critical_speed, rtol=1e-12)
            assert chain.pieces[0].u_a == 0.0 and chain.pieces[-1].u_b == 1.0
            assert all(a.u_b == b.u_a for a, b in zip(chain.pieces, chain.pieces[1:]))
            tab = ArcLengthTable(curve)
            assert abs(chain.s_end - tab.total_length) <= 1e-12 * tab.total_length
            uu = np.linspace(0.0, 1.0, 3001)
            assert np.abs(chain.s_of_u(uu) - tab.s_of_u(uu)).max() <= 1e-12 * tab.total_length
            ss = np.linspace(0.0, chain.s_end, 3001)
            assert np.abs(chain.s_of_u(chain.u_of_s(ss)) - ss).max() <= 1e-12 * tab.total_length


def test_piece_arc_length_against_scipy_quadrature(butterfly_curve):
    for a, b in ((0.0, 0.013), (0.31, 0.47), (0.9, 1.0)):
        t = ArcLengthTable(butterfly_curve, interval=(a, b))
        ref, err = quad(lambda u: float(butterfly_curve.speed(np.array([u]))[0]), a, b, limit=500,
                        epsabs=1e-13, epsrel=1e-13, points=[k for k in butterfly_curve.span_breaks if a < k < b])
        assert abs(t.total_length - ref) <= 1e-11
        assert t.u_of_s(np.array([0.0]))[0] == a and t.u_of_s(np.array([t.total_length]))[0] == b
    with pytest.raises(ValueError, match="interval"):
        ArcLengthTable(butterfly_curve, interval=(0.5, 0.5))


def test_a_long_line_is_split_at_the_feedrate_and_still_matches_whole_job():
    doc = read_document({"units": "mm", "degree": 3, "control_points": [[0, 0], [700, 1], [1400, -1], [2000, 0]],
                          "limits": {"feedrate": 100.0}})
    plan = plan_curve(doc)
    planner, chunks, smp = windowed(doc)
    assert planner.stats.splits >= 5
    assert_same_junctions(planner, plan)
    assert smp.t.size == plan.samples.t.size
    assert_limits_and_end(planner, smp)
    # the look-ahead stays a few blocks of max_block_time long, not the 20 s line
    assert planner.stats.max_lookahead_length <= 8.0 * LookaheadConfig().max_block_time * doc.limits.feedrate


def test_corners_stop_and_match_whole_job():
    rng = np.random.default_rng(5)
    pts = np.cumsum(rng.uniform(-10, 10, (25, 2)) + [8, 0], axis=0)
    doc = read_document({"units": "mm", "degree": 1, "control_points": pts.tolist()})
    plan = plan_curve(doc)
    planner, chunks, smp = windowed(doc)
    assert sum(j.reason == "corner" for j in planner.junctions) == 23
    assert all(j.speed == 0.0 for j in planner.junctions if j.reason == "corner")
    assert_same_junctions(planner, plan)
    assert smp.t.size == plan.samples.t.size
    assert_limits_and_end(planner, smp)


def test_repaired_curves_keep_every_limit():
    """The circle: its constant curvature needs the repair (blocks capped below the feedrate)."""
    r = np.sqrt(0.5)
    doc = read_document({"units": "mm", "degree": 2,
                          "control_points": [[20, 0], [20, 20], [0, 20], [-20, 20], [-20, 0], [-20, -20], [0, -20],
                                             [20, -20], [20, 0]],
                          "weights": [1, r, 1, r, 1, r, 1, r, 1],
                          "knots": [0, 0, 0, .25, .25, .5, .5, .75, .75, 1, 1, 1]})
    plan = plan_curve(doc)
    planner, chunks, smp = windowed(doc)
    assert_limits_and_end(planner, smp)
    assert abs(smp.t.size / plan.samples.t.size - 1.0) <= 0.02


def test_dense_critical_points_force_decoupling_and_keep_the_look_ahead_bounded():
    """A tight zigzag: a critical point every 2 mm at ~70 mm/s, no block long enough to decouple."""
    n = 600
    pts = np.column_stack([np.arange(n) * 2.0, np.where(np.arange(n) % 2 == 0, 0.0, 1.2)])
    doc = read_document({"units": "mm", "degree": 3, "control_points": pts.tolist(), "limits": {"feedrate": 100.0}})
    cfg = PlannerConfig(curvature_samples=200 * n + 1)
    plan = plan_curve(doc, cfg)
    planner, chunks, smp = windowed(doc, cfg)
    assert planner.stats.forced_decouplings >= 2
    la = LookaheadConfig()
    assert planner.stats.max_lookahead_length <= (la.max_lookahead_time + 2 * la.piece_time) * doc.limits.feedrate
    assert planner.total_length >= 2.4 * planner.stats.max_lookahead_length
    assert_limits_and_end(planner, smp)
    assert 1.0 <= smp.t.size / plan.samples.t.size <= 1.05      # slower only where forced


def test_the_paper_method_is_refused(butterfly_doc):
    with pytest.raises(ValueError, match="method"):
        plan_lookahead(butterfly_doc, PlannerConfig(method="paper"))


@st.composite
def long_random_curves(draw):
    seed = draw(st.integers(0, 10_000))
    points = draw(st.integers(60, 400))
    d = random_spiral(seed, points, step_mm=draw(st.floats(1.0, 8.0)), turn=draw(st.floats(0.05, 0.6)))
    d["limits"] = {"feedrate": draw(st.floats(20.0, 200.0)),
                   "max_tangential_acceleration": draw(st.floats(200.0, 5000.0)),
                   "max_jerk": draw(st.floats(5e3, 1e5)),
                   "max_centripetal_acceleration": draw(st.floats(200.0, 5000.0)),
                   "chord_error": draw(st.floats(1e-4, 5e-3)), "period": 0.001}
    return d


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(long_random_curves(), st.integers(50, 2000))
def test_random_long_curves_keep_every_guarantee_and_match_whole_job(d, chunk):
    doc = read_document(d)
    cfg = PlannerConfig(curvature_samples=200 * len(d["control_points"]) + 1)
    planner, chunks, smp = windowed(doc, cfg, LookaheadConfig(chunk_samples=chunk))
    assert_limits_and_end(planner, smp)
    assert planner.figures.feed_fluctuation_max <= 1e-8
    try:
        plan = plan_curve(doc, cfg)
    except PlanningError:
        return
    whole_repaired = any(j.reason.startswith("added") for j in plan.junctions) or plan.repair_iterations
    if not whole_repaired and planner.stats.repairs == 0 and planner.stats.forced_decouplings == 0:
        assert_same_junctions(planner, plan)
        assert smp.t.size == plan.samples.t.size


def test_chunk_size_does_not_change_the_samples_and_piece_size_only_rounding(butterfly_doc, butterfly_windowed):
    planner, _, smp = butterfly_windowed
    _, _, other = windowed(butterfly_doc, la=LookaheadConfig(chunk_samples=777))
    for name in ("t", "u", "s", "v", "a", "j", "points"):
        assert np.array_equal(getattr(other, name), getattr(smp, name)), name
    # a short first chunk (the node's start-up) changes the chunking only
    _, chunks, first = windowed(butterfly_doc, la=LookaheadConfig(first_chunk_samples=100))
    assert [len(c) for c in chunks[:3]] == [100, 500, 500] and [c.k0 for c in chunks[:3]] == [0, 100, 600]
    for name in ("t", "u", "s", "v", "a", "j", "points"):
        assert np.array_equal(getattr(first, name), getattr(smp, name)), name
    with pytest.raises(ValueError, match="first_chunk_samples"):
        LookaheadConfig(first_chunk_samples=0)
    for piece_time in (0.3, 3.0):
        p2, _, s2 = windowed(butterfly_doc, la=LookaheadConfig(piece_time=piece_time))
        assert s2.t.size == smp.t.size
        np.testing.assert_allclose([j.speed for j in p2.junctions], [j.speed for j in planner.junctions],
                                   rtol=1e-12, atol=1e-12)
        assert np.abs(s2.s - smp.s).max() <= 1e-9
