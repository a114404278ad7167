"""Feed override, hold and resume through the robot pipeline (robot.stream_job.StreamJob.retime +
ros.stream_feed.ChunkFeed.retime, in this process, no DDS): a job streamed row by row as the
streamer reads it, re-timed mid-curve. Checked on the streamed rows themselves: v, a_t, j within
the document's limits at every setpoint (the feed rows, and divided differences of s), the path
unchanged (FK of the streamed joints on the curve), the exact end at u = 1 with v = 0, joint
velocity and acceleration within the limits (divided differences of the streamed joints)."""
import contextlib
import time

import numpy as np
import pytest

from nurbs_interp_ros.config import planner_config, read_document
from nurbs_interp_ros.robot.config import load_robot_config
from nurbs_interp_ros.robot.curve import BaseFrameCurve, contour_errors
from nurbs_interp_ros.robot.ik import PenIk
from nurbs_interp_ros.robot.model import RobotModel
from nurbs_interp_ros.robot.stream_job import start_stream_job
from nurbs_interp_ros.ros.stream_feed import ChunkFeed

pytestmark = pytest.mark.pinocchio
CFG = load_robot_config()
TOL = 1.0 + 1e-6


@pytest.fixture(scope="module")
def robot():
    return RobotModel(CFG.model)


def wait_rows(feed, k, timeout=30.0):
    """Until the feed has row k or has ended (the node's streamer is 1 kHz slower than the planner)."""
    end = time.monotonic() + timeout
    while not feed.available(k) and not feed.done and feed.trouble is None and time.monotonic() < end:
        time.sleep(0.001)


def retime(feed, k, scale):
    """Ask for a re-timing after k and wait until it is spliced in (the node's streamer reads
    1 setpoint per ms and asks 20 ahead; this reader would otherwise outrun every re-timing)."""
    assert feed.retime(k, scale) == k
    wait_spliced(feed)


def wait_spliced(feed, timeout=30.0):
    """Until the re-timing asked for is spliced in (or the feed failed)."""
    end = time.monotonic() + timeout
    while feed._pending is not None and feed.trouble is None and time.monotonic() < end:
        time.sleep(0.0005)


@contextlib.contextmanager
def feed_of(job):
    """The ChunkFeed of ``job`` (the feed and the job closed after)."""
    feed = ChunkFeed(job, start=0)
    try:
        yield job, feed
    finally:
        feed.close()
        job.close()


def job_feed(robot, doc, feed_scale=1.0):
    """A windowed job of ``doc`` in this process and its ChunkFeed (a context manager)."""
    return feed_of(start_stream_job(doc, planner_config(), CFG, period=1e-3, robot=robot,
                                    ik=PenIk(robot, CFG.ik), feed_scale=feed_scale))


def remote_feed(doc, cfg, prepare=lambda job: None):
    """A job in the planning process (ros.stream_worker) and its ChunkFeed (a context manager);
    ``prepare(job)`` before the feed starts reading it."""
    from nurbs_interp_ros.ros.stream_worker import RemoteStreamJob
    job = RemoteStreamJob(doc, planner_config(), cfg, 1e-3)
    prepare(job)
    return feed_of(job)


def read_to_end(feed, rows, k, limit=40_000):
    """Rows k .. the end (at most ``limit``) appended to ``rows``."""
    while k < len(feed) and k < limit:
        rows.append(feed.get(k))
        k += 1


def assert_below(v, first, scale, doc):
    """After a change's jerk-limited transition (300 setpoints), v stays under the new cap."""
    assert np.max(v[first + 300:first + 800]) <= scale * doc.limits.feedrate * 1e-3 * TOL


def stream(doc, robot, actions, feed_scale=1.0, hold_rows=300, limit=40_000):
    """Read every row; ``actions``: {curve setpoint index: feed scale} applied when the reader is
    there (re-timed after index + 20, the node's reaction); 0 holds, then resumes at the next
    action's scale after ``hold_rows`` held rows."""
    rows, held_since, pending = [], None, dict(actions)
    with job_feed(robot, doc, feed_scale) as (job, feed):
        k = 0
        while k < len(feed) and k < limit:
            if k in pending:
                scale = pending.pop(k)
                wait_rows(feed, k + 20)
                retime(feed, k + 20, scale)
            if feed.held and held_since is None and k >= feed.held_index:
                held_since = k
            if held_since is not None and k - held_since == hold_rows and pending:
                nxt = min(pending)
                scale = pending.pop(nxt)
                retime(feed, k + 20, scale)
                held_since = None
            rows.append(feed.get(k))
            k += 1
    assert feed.trouble is None, feed.trouble
    return job, rows


def check_rows(doc, robot, rows, caps):
    lim = doc.limits
    sc = doc.length_scale_to_m
    q = np.array([r[0] for r in rows])
    f = np.array([r[3] for r in rows])
    u, s, v, a, j = f.T
    vmax = max(caps) * lim.feedrate * sc
    assert np.all(v <= vmax * TOL) and np.all(v >= -1e-12)
    assert np.all(np.abs(a) <= lim.max_tangential_acceleration * sc * TOL)
    assert np.all(np.abs(j) <= lim.max_jerk * sc * TOL)
    T = lim.period
    # divided differences of the streamed path position: no jump at a splice
    dv = np.diff(s) / T
    assert np.max(np.abs(dv - 0.5 * (v[1:] + v[:-1]))) < 0.01 * lim.feedrate * sc
    da = np.diff(v) / T
    assert np.max(np.abs(da)) <= lim.max_tangential_acceleration * sc * 1.02
    assert np.all(np.diff(s) >= -1e-12) and np.all(np.diff(u) >= -1e-15)
    assert u[-1] == 1.0 and v[-1] == 0.0 and a[-1] == 0.0
    # the path: FK of the streamed joints lies on the curve (IK residual, not the timing)
    curve = BaseFrameCurve.from_document(doc, CFG.placement)
    pen = robot.pen_positions(q[::7])
    assert np.max(contour_errors(curve, pen)) < 1e-9
    # the joints: velocity and acceleration by divided differences within the limits
    qd = np.diff(q, axis=0) / T
    qdd = np.diff(q, 2, axis=0) / T ** 2
    assert np.all(np.abs(qd) <= robot.velocity_limit * CFG.limits.velocity_scale * TOL)
    assert np.all(np.abs(qdd) <= np.asarray(CFG.limits.acceleration) * TOL)
    return u, s, v


def test_override_steps_mid_curve_keep_every_limit_and_the_exact_end(robot, butterfly_doc):
    job, rows = stream(butterfly_doc, robot, {800: 0.5, 1800: 1.5, 2600: 0.2, 3400: 1.0})
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.5])
    sc = butterfly_doc.length_scale_to_m * butterfly_doc.limits.feedrate
    # the speed follows the override: after each change and its transition (a jerk-limited
    # change of at most 0.1 m/s: 2 sqrt(dv / J) + dv / A < 0.3 s here) below the new cap
    assert np.max(v[820 + 300:1800]) <= 0.5 * sc * TOL and np.max(v[2620 + 300:3400]) <= 0.2 * sc * TOL
    assert job.retimings == 4


def test_hold_then_resume_reaches_the_end_and_holds_at_rest(robot, butterfly_doc):
    job, rows = stream(butterfly_doc, robot, {1500: 0.0, 10**9: 1.0})
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.0])
    rest = np.flatnonzero(v == 0.0)
    held = rest[(rest > 1500) & (rest < len(rows) - 1)]
    assert held.size >= 300                          # held on the path, at rest
    assert np.ptp(s[held]) == 0.0 and 0.0 < u[held[0]] < 1.0
    assert job.retimings == 2


def test_a_hold_within_the_final_stop_horizon_is_refused_and_the_job_ends(robot, butterfly_doc):
    """Within a path stop's horizon of the curve's end (the plan complete) a re-timing is refused:
    the job ends as planned, exactly at u = 1 with v = 0."""
    n = len(stream(butterfly_doc, robot, {})[1])
    rows = []
    with job_feed(robot, butterfly_doc) as (job, feed):
        k = 0
        while k < len(feed):
            if k == n - 60:
                wait_rows(feed, n - 1)
                assert feed.done and feed.retime(k + 20, 0.0) is None
            rows.append(feed.get(k))
            k += 1
    check_rows(butterfly_doc, robot, rows, [1.0])
    assert len(rows) == n and not feed.held


def test_bad_feed_scales_are_refused_by_name(robot, butterfly_doc):
    job = start_stream_job(butterfly_doc, planner_config(), CFG, period=1e-3, robot=robot,
                           ik=PenIk(robot, CFG.ik))
    try:
        for bad in (-0.1, float("nan"), float("inf")):
            with pytest.raises(ValueError, match="feed_scale"):
                job.retime(10, bad)
    finally:
        job.close()


def test_a_re_timing_that_arrives_too_late_is_asked_again_further_ahead(robot, butterfly_doc):
    """The stream never waits for a slow re-timing: the old rows go on, and a re-timing whose first
    chunk comes after the streamer passed its setpoint is asked for again further ahead (here
    made late on purpose: its request is held back until the reader has passed it)."""
    held_back, rows = [], []
    with job_feed(robot, butterfly_doc) as (job, feed):
        real = job.retime
        job.retime = lambda *a, **kw: held_back.append((a, kw)) if not held_back else real(*a, **kw)
        for k in range(800):
            rows.append(feed.get(k))
        wait_rows(feed, 1000)
        assert feed.retime(805, 0.5) == 805
        for k in range(800, 830):                  # past 805 before the re-timing is even planned
            rows.append(feed.get(k))
        a, kw = held_back[0]
        real(*a, **kw)
        wait_spliced(feed)
        read_to_end(feed, rows, 830)
    assert feed.trouble is None, feed.trouble
    assert feed.retries >= 1 and min(feed.spliced.values()) > 830
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.0])
    assert_below(v, min(feed.spliced.values()), 0.5, butterfly_doc)


def test_a_re_timing_beyond_the_rows_there_are_waits_for_them(robot, butterfly_doc):
    """Asked for further ahead than the rows planned so far, a re-timing is sent only once the rows
    reach that far ahead of the reader: once the planning process switches to it, no more of the
    running plan's rows come, so asking at the last row would leave the stream waiting there."""
    asked, rows = [], []
    with job_feed(robot, butterfly_doc) as (job, feed):
        real = job.retime
        job.retime = lambda i, *a, **kw: (asked.append((i, feed._ready)), real(i, *a, **kw))[1]
        assert not feed.available(700)
        assert feed.retime(700, 0.5) == 700 and asked == []      # waits: rows up to 700 not there yet
        rows.append(feed.get(0))
        wait_rows(feed, 701)
        wait_spliced(feed)
        read_to_end(feed, rows, 1)
    assert feed.trouble is None, feed.trouble
    assert len(asked) == 1
    index, ready = asked[0]
    assert ready - 1 >= index >= 700              # sent once the rows reached it, as far ahead
    first = min(feed.spliced.values())
    assert first == index + 1
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.0])
    assert_below(v, first, 0.5, butterfly_doc)


def test_a_faster_re_timing_goes_out_once_its_own_rows_are_checked(robot, butterfly_doc):
    """A faster plan's first chunks need not wait for a path stop's horizon of its own checks:
    the running plan has checked the path far enough ahead (every position-dependent check) that
    a stop from each of them (its actual distance) stays on it; their joint velocity and
    acceleration at the faster timing are checked before they go out (check_rows: at every row)."""
    rows = []
    with job_feed(robot, butterfly_doc) as (job, feed):
        for k in range(600):
            rows.append(feed.get(k))
        wait_rows(feed, 1500)
        first_stream = job.stream
        retime(feed, 620, 1.5)
        retimed = job.stream
        read_to_end(feed, rows, 600)
    assert feed.trouble is None, feed.trouble
    assert retimed is not first_stream and retimed.trusted_releases >= 1
    check_rows(butterfly_doc, robot, rows, [1.5])


def test_an_override_the_joints_cannot_follow_is_capped_and_the_job_ends_within_the_limits(robot, butterfly_doc):
    """Through the planning process (where override_capped is decided, ros.stream_server): the
    joint velocity limits scaled so that the butterfly passes at 1.0 (82 % of them) and not at
    1.5 (123 %); an override to 1.5 mid-curve is lowered in 10 % steps ('capped', with the
    reason) instead of failing the job. Every streamed joint velocity within the limit, the path
    limits at every row, the exact end."""
    scale_v = 0.18
    slow = CFG.replace(limits={"velocity_scale": scale_v})
    events, rows = [], []

    def listen(job):
        job.listener = lambda kind, info: events.append((kind, info))
    with remote_feed(butterfly_doc, slow, listen) as (job, feed):
        for k in range(300):                # before the joints' fastest stretch (~0.5-0.6 s)
            rows.append(feed.get(k))
        wait_rows(feed, 320)
        retime(feed, 320, 1.5)
        read_to_end(feed, rows, 300)
    assert feed.trouble is None, feed.trouble
    capped = [info for kind, info in events if kind == "capped"]
    print("capped:", [(c["feed_scale"], c["reason"]) for c in capped])
    assert capped and all("velocity" in c["reason"] for c in capped), events
    scales = [c["feed_scale"] for c in capped]
    assert np.allclose(scales, 1.5 * 0.9 ** np.arange(1, len(scales) + 1)) and scales[-1] >= 1.0
    q = np.array([r[0] for r in rows])
    u, s, v, a, j = np.array([r[3] for r in rows]).T
    lim, sc = butterfly_doc.limits, butterfly_doc.length_scale_to_m
    assert np.all(np.abs(np.diff(q, axis=0)) / lim.period <= robot.velocity_limit * scale_v * TOL)
    assert np.all(v <= 1.5 * lim.feedrate * sc * TOL) and np.all(np.abs(a) <= lim.max_tangential_acceleration * sc * TOL)
    assert np.all(np.abs(j) <= lim.max_jerk * sc * TOL)
    assert np.max(v[400:]) > 1.0 * lim.feedrate * sc            # faster than 1.0, as far as the joints allow
    assert u[-1] == 1.0 and v[-1] == 0.0
