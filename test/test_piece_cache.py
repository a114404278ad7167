"""The job's piece cache (core.curve_pieces.PieceCache, plan_lookahead(pieces=)): the first plan
with it is the plan without it bit for bit; a re-timed plan on the running plan's pieces gives the
samples of one that cuts its own pieces at the state, to the bound its differences have (below);
it keeps every limit (measured from the samples, test_retime.check_motion); the cache stays bounded
over a long job re-timed many times, and bad input is refused by name.

Why a re-timed plan with the cache is not bit-identical to one without. (1) The look-ahead: the
transition is chosen in the window as far as the pieces reach (beyond it the envelope must leave
room to stop), and the cached pieces end elsewhere than those cut at the state, so where that
bound binds the transition ends at another junction or speed (both plans keep every limit; near
the curve's end the cached piece holds the end and its transition ends faster: tested). (2) After
the transition the window's "split" junctions are placed from the pieces' ends (lookahead._extend)
and the look-ahead reaches elsewhere, so the rest of the motion may differ (both keep every limit;
measured: the same duration to ~1 % at most). (3) A state on the running plan's own brake to a
junction is on the edge of transition_motion's branches (brake to the cap, then on; or straight),
which rounding decides, so the transition itself may differ. (4) Within agreeing transitions: without it the first
piece starts at the grid interval holding the state, with s_a set so that s(u_state) = s_state,
and its own arc-length table; with it the pieces are the running plan's (other boundaries, tables
and s offsets). Both tables give s(u) to their tolerance (~1e-14 of a piece's length), and the
golden-section refinement of a curvature maximum runs in another batch (agreeing to
MAXIMUM_U_TOL = 1e-14 in u), so junction arc lengths differ by ~1e-13 and the S-curves and u(s) by
rounding: measured on 175 re-timings of the butterfly |du| <= 4e-14, |ds| <= 2e-12, |dv| <= 2e-11,
|da| <= 6e-10, dj = 0 typically; Ruckig's time-optimal motion to the junction amplifies the ~1e-13
shift of its distance on a running brake (up to 5e-12 in u seen). The bounds below: 1e-9 relative.
"""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nurbs_interp_ros.config import read_document
from nurbs_interp_ros.core.curve_pieces import PieceCache
from nurbs_interp_ros.core.long_curves import curvature_samples_for
from nurbs_interp_ros.core.lookahead import LookaheadConfig, collect, plan_lookahead
from nurbs_interp_ros.core.path_state import MIN_FEED_SCALE, state_of_chunk
from nurbs_interp_ros.core.plan import PlannerConfig, curve_from_document

from conftest import butterfly_chain
from test_retime import check_motion

FIELDS = ("t", "u", "points", "s", "v", "a", "j")
LA = LookaheadConfig(chunk_samples=100, first_chunk_samples=20, keep_records=False)


class Cached:
    """A document's windowed plan run with a cache that keeps everything (the states' pieces)."""

    def __init__(self, doc, cfg):
        self.doc, self.cfg = doc, cfg
        self.curve = curve_from_document(doc)
        self.cache = PieceCache(keep_length=1e12)
        self.chunks = list(plan_lookahead(doc, cfg, LA, pieces=self.cache))
        self.smp = collect(self.chunks)

    def state(self, i: int):
        for c in self.chunks:
            if i < len(c):
                return state_of_chunk(c, i)
            i -= len(c)
        raise IndexError(i)


@pytest.fixture(scope="module")
def butterfly(butterfly_doc):
    return Cached(butterfly_doc, PlannerConfig())


@pytest.fixture(scope="module")
def chain2():
    return Cached(read_document(butterfly_chain(2)), PlannerConfig(curvature_samples=curvature_samples_for(2)))


@pytest.mark.parametrize("which", ["butterfly", "chain2"])
def test_first_plan_with_a_cache_is_the_plan_without_bit_for_bit(which, request):
    run = request.getfixturevalue(which)
    ref = collect(plan_lookahead(run.doc, run.cfg, LA))
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(run.smp, f), getattr(ref, f), err_msg=f)
    assert len(run.cache) >= 2
    lo, hi = run.cache.span
    assert lo == 0.0 and hi == pytest.approx(run.smp.s[-1], rel=1e-12)


def assert_close_to_uncached(run, start, scale) -> bool:
    """Both plans keep every limit; where their transitions end at the same junction (to 1e-12 in
    u) with the same speed (to 1e-9 V) and duration (to 1e-9 s), the transitions' samples (the first chunk at least) agree to
    the rounding bound. True then."""
    lim = run.doc.limits
    cap = max(scale * lim.feedrate, 1e-300)
    ref_pl = plan_lookahead(run.doc, run.cfg, LA, start=start, feed_scale=scale)
    ref = collect(ref_pl)
    pl = plan_lookahead(run.doc, run.cfg, LA, start=start, feed_scale=scale, pieces=run.cache)
    smp = collect(pl)
    for p, m in ((pl, smp), (ref_pl, ref)):
        check_motion(run.curve, lim, start, m, cap, held=p.held)
        assert p.held == (scale < MIN_FEED_SCALE and m.u[-1] < 1.0)
    a, b = pl.stats.transition_end, ref_pl.stats.transition_end
    if len(a) != len(b) or (a and (abs(a[0] - b[0]) > 1e-12 or abs(a[1] - b[1]) > 1e-9 * lim.feedrate
                                   or abs(a[2] - b[2]) > 1e-9)):
        return False
    assert pl.held == ref_pl.held
    # the transition's samples (up to its junction; all of a hold's): the same to rounding
    n = int(np.count_nonzero(ref.u < a[0])) if a else ref.t.size
    assert n >= min(LA.first_chunk_samples, ref.t.size) and smp.t.size >= n
    np.testing.assert_array_equal(smp.t[:n], ref.t[:n])
    length = float(run.smp.s[-1])
    for f, bound in (("u", 1e-9), ("s", 1e-9 * length), ("v", 1e-7 * lim.feedrate),
                     ("a", 1e-5 * lim.max_tangential_acceleration), ("j", 1e-9 * lim.max_jerk)):
        d = float(np.max(np.abs(getattr(smp, f)[:n] - getattr(ref, f)[:n])))
        assert d <= bound, (f, d, bound, start, scale)
    return True


@pytest.mark.parametrize("where, scale", [(0.0, 0.0), (0.3, 0.5), (0.5, 1.5), (0.7, 0.2), (0.45, 1.0)])
def test_retimed_with_the_cache_gives_the_samples_without_it(butterfly, where, scale):
    assert assert_close_to_uncached(butterfly, butterfly.state(int(where * (butterfly.smp.t.size - 1))), scale)


def test_a_cached_look_ahead_reaching_the_end_may_end_the_transition_faster(butterfly):
    """Near the end the cached piece holds the curve's end, the state's own first pieces do not:
    without the cache the transition's last junction must leave room to stop where its look-ahead
    ends (backward_envelope), so it ends slower. Both keep every limit (checked)."""
    start = butterfly.state(int(0.9 * (butterfly.smp.t.size - 1)))
    assert not assert_close_to_uncached(butterfly, start, 1.0)
    pl = plan_lookahead(butterfly.doc, butterfly.cfg, LA, start=start, feed_scale=1.0, pieces=butterfly.cache)
    ref = plan_lookahead(butterfly.doc, butterfly.cfg, LA, start=start, feed_scale=1.0)
    collect(pl), collect(ref)
    assert pl.stats.transition_end[1] > ref.stats.transition_end[1] and pl.duration <= ref.duration


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(where=st.floats(0.0, 0.995), scale=st.sampled_from([0.0, 0.2, 0.5, 1.0, 1.5]) | st.floats(0.0, 1.5))
def test_butterfly_retime_with_the_cache_matches_without(butterfly, where, scale):
    start = butterfly.state(int(where * (butterfly.smp.t.size - 1)))
    assert_close_to_uncached(butterfly, start, scale)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(where=st.floats(0.0, 0.995), scale=st.sampled_from([0.0, 0.2, 0.5, 1.0, 1.5]))
def test_chain_retime_with_the_cache_matches_without(chain2, where, scale):
    start = chain2.state(int(where * (chain2.smp.t.size - 1)))
    assert_close_to_uncached(chain2, start, scale)


def test_a_retimed_plan_starts_on_the_cached_piece(butterfly):
    start = butterfly.state(2500)
    pl = plan_lookahead(butterfly.doc, butterfly.cfg, LA, start=start, feed_scale=0.5, pieces=butterfly.cache)
    next(iter(pl))
    held = butterfly.cache.piece_at(start.u)
    assert held is not None and held.u_a <= start.u < held.u_b
    assert pl.stats.pieces >= 1 and pl.chain.pieces
    for p in pl.chain.pieces:                  # the running plan's pieces, not new ones
        stored = butterfly.cache.get(p.i0)
        assert stored is not None and stored.table is p.table and stored.s_a == p.s_a and stored.i1 == p.i1


def test_the_cache_stays_bounded_over_a_long_job_with_many_retimings():
    """Six butterflies, re-timed every 1.1 s of planned samples at 0.5 s behind the plan's position,
    cycling through feed scales 0.2 .. 1.5 (a hold would end the motion): the cache never holds more than its keep length plus the
    look-ahead, every re-timing after the first seconds starts on a cached piece, the motion
    reaches the end."""
    copies = 6
    doc = read_document(butterfly_chain(copies))
    cfg = PlannerConfig(curvature_samples=curvature_samples_for(copies))
    lim = doc.limits
    keep = 2.0 * lim.feedrate
    cache = PieceCache(keep_length=keep)
    planner = plan_lookahead(doc, cfg, LA, pieces=cache)
    scales = [0.5, 1.5, 0.2, 1.0, 1.2]
    seen, hits, retimings, most, since = [], 0, 0, 0, 0
    it = iter(planner)
    while True:
        chunk = next(it, None)
        if chunk is None:
            break
        seen.extend(state_of_chunk(chunk, i) for i in range(len(chunk)))
        most = max(most, len(cache))
        if len(cache) > 1:      # nothing kept that ends more than keep behind the stream's position
            assert cache.span[0] + cache._pieces[0].table.total_length >= seen[-1].s - keep - 1e-9 * seen[-1].s
        since += len(chunk)
        if len(seen) >= 1100 and since >= 1100 and not chunk.last:
            since, start = 0, seen[-500]
            hits += cache.piece_at(start.u) is not None
            scale = scales[retimings % len(scales)]
            planner = plan_lookahead(doc, cfg, LA, start=start, feed_scale=scale, pieces=cache)
            it, seen = iter(planner), seen[:-499]
            retimings += 1
    assert retimings >= 25
    assert hits == retimings
    # keep length + look-ahead (<= 4 s at the feedrate + a piece) in pieces of >= ~1 s at the
    # lowest cap used (0.2 x the feedrate): a bound, far below the job's ~60 pieces
    assert most <= 12, most
    assert planner.u_end == 1.0 and planner.end_speed == 0.0
    assert planner.figures is not None and not planner.figures.violations
    assert np.all(np.diff([s.k for s in seen]) == 1) and seen[-1].u == 1.0
    print("retimings", retimings, "most pieces", most)


def test_a_state_the_cache_no_longer_holds_falls_back_to_its_own_pieces(butterfly_doc):
    cache = PieceCache(keep_length=50.0)
    chunks = list(plan_lookahead(butterfly_doc, PlannerConfig(), LA, pieces=cache))
    start = state_of_chunk(chunks[3], 5)                  # far behind the end the plan reached
    assert cache.piece_at(start.u) is None
    pl = plan_lookahead(butterfly_doc, PlannerConfig(), LA, start=start, feed_scale=0.5, pieces=cache)
    smp = collect(pl)
    ref = collect(plan_lookahead(butterfly_doc, PlannerConfig(), LA, start=start, feed_scale=0.5))
    for f in FIELDS:                                       # the pieces cut at the state, as without a cache
        np.testing.assert_array_equal(getattr(smp, f), getattr(ref, f), err_msg=f)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "far", True])
def test_bad_keep_length_is_refused(bad):
    with pytest.raises(ValueError, match="keep_length"):
        PieceCache(keep_length=bad)


def test_a_cache_of_another_curve_or_grid_is_refused(butterfly, butterfly_doc):
    with pytest.raises(ValueError, match="pieces"):
        plan_lookahead(butterfly_doc, butterfly.cfg, LA, pieces="cache")
    other = read_document(butterfly_chain(2))
    with pytest.raises(ValueError, match="pieces"):
        plan_lookahead(other, PlannerConfig(curvature_samples=curvature_samples_for(2)), LA, pieces=butterfly.cache)
    with pytest.raises(ValueError, match="pieces"):
        plan_lookahead(butterfly_doc, PlannerConfig(curvature_samples=50_001), LA, pieces=butterfly.cache)
