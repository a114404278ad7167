"""A feed hold made by the node itself (ros.stream_hold.hold_in_node), on the robot pipeline in
this process (robot.stream_job + ros.stream_feed.ChunkFeed, no DDS) and through the planning
process: the stop starts a few setpoints ahead of the reader, keeps the document's limits and the
path, comes to rest and holds; the planning process plans no more of the old plan; a resume
from the held state ends exactly at u = 1 with v = 0. Checked on the rows read, as
test_stream_override does (its check_rows), and against Ruckig's time-optimal stop."""
import threading
import time

import numpy as np
import pytest

from nurbs_interp_ros.robot.ik import PenIk, PlanRejected
from nurbs_interp_ros.ros.stream_hold import SetupEstimate, hold_in_node
from test_stream_override import (CFG, check_rows, job_feed, read_to_end, remote_feed, robot,  # noqa: F401
                                  wait_rows, wait_spliced)

pytestmark = pytest.mark.pinocchio


def ruckig_stop(s0, v0, a0, lim, minimum_duration=None):
    """Ruckig's jerk-limited stop to rest from (s0, v0, a0), time-optimal or lasting
    ``minimum_duration``: (duration, distance)."""
    from ruckig import ControlInterface, InputParameter, Ruckig, Trajectory
    inp = InputParameter(1)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = [s0], [v0], [a0]
    inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration = [lim.feedrate], [lim.max_tangential_acceleration]
    inp.max_jerk = [lim.max_jerk]
    if minimum_duration is not None:
        inp.minimum_duration = minimum_duration
    traj = Trajectory(1)
    Ruckig(1).calculate(inp, traj)
    return traj.duration, traj.at_time(traj.duration)[0][0] - s0


def hold_at(feed, rows, robot, k_hold: int):
    """Read rows 0 .. k_hold - 1 into ``rows`` (100 more planned), then hold in the node: (k, HoldStart)."""
    k = read(feed, rows, 0, k_hold)
    wait_rows(feed, k_hold + 100)
    h = hold_in_node(feed, PenIk(robot, CFG.ik), robot, CFG)
    assert h is not None
    return k, h


def chunk_counter():
    """(prepare, arrived, lock) for remote_feed: ``arrived`` gets (monotonic time, generation) of
    every chunk the planning process sends."""
    arrived, lock = [], threading.Lock()

    def prepare(job):
        real = job._chunk

        def counted(d):
            with lock:
                arrived.append((time.monotonic(), d.get("gen")))
            return real(d)
        job._chunk = counted
    return prepare, arrived, lock


def read(feed, rows, k, n):
    for i in range(k, k + n):
        rows.append(feed.get(i))
    return k + n


def test_a_hold_in_the_node_stops_at_once_on_the_path_and_resumes_to_the_exact_end(robot, butterfly_doc):
    rows = []
    with job_feed(robot, butterfly_doc) as (job, feed):
        k = read(feed, rows, 0, 1500)
        wait_rows(feed, 1600)
        gen_before = job.gen
        h = hold_in_node(feed, PenIk(robot, CFG.ik), robot, CFG)
        assert h is not None and h.index == 1500 + SetupEstimate().lead() and h.setpoints > 50
        assert job.held and job.gen == h.gen != gen_before      # the plan paused at the node's generation
        assert job.next_chunk() is None                          # no more of the old plan is planned
        k = read(feed, rows, k, h.setpoints + 400)
        assert feed.held and feed.held_index == h.index + h.setpoints - 1
        assert feed.retime(k + 20, 1.0) == k + 20
        wait_spliced(feed)
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.0])
    f = np.array([r[3] for r in rows])
    a = f[:, 3]
    i0, n = h.index, h.setpoints
    assert v[i0 + n - 1] == 0.0 and np.ptp(s[i0 + n - 1:i0 + n + 350]) == 0.0       # at rest, held
    lim, sc = butterfly_doc.limits, butterfly_doc.length_scale_to_m
    state = (s[i0 - 1] / sc, v[i0 - 1] / sc, a[i0 - 1] / sc, lim)
    duration, _ = ruckig_stop(*state)
    # from the state of setpoint i0 - 1: Ruckig's time-optimal stop, stretched to whole periods
    assert n == int(np.ceil(duration / lim.period - 1e-9))
    _, distance = ruckig_stop(*state, minimum_duration=n * lim.period)
    assert (s[i0 + n - 1] - s[i0 - 1]) / sc == pytest.approx(distance, rel=1e-9)
    assert job.retimings == 1                                    # the resume (the hold was the node's)


def test_a_hold_in_the_node_within_the_final_stop_horizon_is_not_made(robot, butterfly_doc):
    """Within a path stop's horizon of the end of the complete plan no hold is made (the caller's
    re-timing refuses it too: test_stream_override); the job ends as planned."""
    rows = []
    with job_feed(robot, butterfly_doc) as (job, feed):
        k = 0
        while not feed.done:
            k = read(feed, rows, k, 100)
        n_total = len(feed)
        k = read(feed, rows, k, n_total - 60 - k)
        assert hold_in_node(feed, PenIk(robot, CFG.ik), robot, CFG) is None
        read_to_end(feed, rows, k)
    check_rows(butterfly_doc, robot, rows, [1.0])
    assert len(rows) == n_total and not feed.held


def test_a_problem_in_the_holds_own_rows_fails_the_job_with_where_it_lies(robot, butterfly_doc):
    """The stop's rows are checked as every setpoint is: with joint accelerations allowed at a
    tenth of what the stop needs, the check fails the job (``trouble``: the setpoint index in the
    stop, the joint, the reason) instead of handing the row on."""
    with job_feed(robot, butterfly_doc) as (job, feed):
        rows = []
        k = read(feed, rows, 0, 1200)
        wait_rows(feed, 1300)
        tight = CFG.replace(limits={"acceleration": [0.05] * 6})
        h = hold_in_node(feed, PenIk(robot, CFG.ik), robot, tight)
        assert h is not None
        exc = feed.trouble
        assert isinstance(exc, PlanRejected) and "acceleration" in exc.reason, exc
        # (the first check covers setpoint index - 1 too: its acceleration with the stop after it)
        assert h.index - 1 <= exc.index < h.index + h.setpoints and exc.joint in robot.joint_names
        assert not feed.available(h.index)                      # no row of the stop was handed on


def test_through_the_planning_process_the_pause_ends_its_planning_and_the_resume_the_job(robot, butterfly_doc):
    """With the planning process (ros.stream_worker): after the hold's 'pause' at most the chunks
    already in flight (its credit) arrive; the resume from the held state plans on to the end."""
    count_chunks, arrived, lock = chunk_counter()
    rows = []
    with remote_feed(butterfly_doc, CFG, count_chunks) as (job, feed):
        k, h = hold_at(feed, rows, robot, 700)
        t_pause = time.monotonic()
        k = read(feed, rows, k, h.setpoints + 300)
        time.sleep(0.5)                          # the whole butterfly would be planned by now
        with lock:
            after = sum(t > t_pause for t, _ in arrived)
        assert after <= 3, after                 # credit: 3 chunks ahead of the node
        assert feed.held and feed.retime(k + 20, 1.0) == k + 20
        wait_spliced(feed)
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    check_rows(butterfly_doc, robot, rows, [1.0])


def test_a_bug_in_making_the_holds_rows_fails_the_job_instead_of_leaving_the_stream_waiting(
        robot, butterfly_doc, monkeypatch):
    """Anything but a problem of the check (a bug) in the stop's IK ends up in the feed's
    ``error`` (the streamer stops the job on its path and logs the traceback), not in a feed that
    is neither held nor done, whose streamer would wait for rows forever."""
    from nurbs_interp_ros.ros.setpoints import PathStop
    real, calls = PathStop.solve, []

    def broken(self, i):
        calls.append(i)
        if len(calls) == 7:
            raise RuntimeError("a bug in the stop's IK")
        return real(self, i)
    monkeypatch.setattr(PathStop, "solve", broken)
    with job_feed(robot, butterfly_doc) as (job, feed):
        read(feed, [], 0, 1200)
        wait_rows(feed, 1300)
        h = hold_in_node(feed, PenIk(robot, CFG.ik), robot, CFG)
        assert h is not None and isinstance(feed.error, RuntimeError) and feed.trouble is feed.error
        assert not feed.held


def test_after_a_hold_in_the_node_a_continuation_starts_where_the_resume_began(robot, butterfly_doc):
    """StreamJob.continue_at (the planning process's 'continue as it was' and its override cap):
    with nothing of the resumed plan handed on yet it re-times from the resume's own state (the
    held rest), not from the last setpoint of the plan the node's hold replaced."""
    with job_feed(robot, butterfly_doc) as (job, feed):
        k = read(feed, [], 0, 1500)
        wait_rows(feed, 1600)
        h = hold_in_node(feed, PenIk(robot, CFG.ik), robot, CFG)
        old_last = job.last_handed_on()
        read(feed, [], k, h.setpoints + 30)
        q, _, f = feed.held_row
        rest = (float(f[0]), float(f[1]) / job.scale, 0.0, 0.0, 0.0)
        i_rest = feed.held_index
        job.retime(i_rest, 1.0, h.gen + 1, rest, (q, q))
        info = job.continue_at(0.9)
        assert info["index"] == i_rest != old_last and info["u"] == rest[0] and info["s"] == rest[1]


def test_a_continuation_of_a_moving_plan_goes_on_from_its_last_state_not_from_rest(robot, butterfly_doc):
    """continue_at on a moving plan re-times after its last setpoint handed on from that
    setpoint's state: the next chunk's first speed follows on within a_t x T (it began at rest
    before: a jump of the whole speed)."""
    with job_feed(robot, butterfly_doc) as (job, feed):
        read(feed, [], 0, 600)
        wait_rows(feed, 900)
        last = job._history[-1]
        v_end = float(last.samples.v[-1])
        assert v_end > 10.0                          # moving [mm/s]
        job.continue_at(1.0)
        chunk = job.next_chunk()
        lim = butterfly_doc.limits
        assert chunk.k0 == last.k0 + len(last)
        assert abs(float(chunk.samples.v[0]) - v_end) <= lim.max_tangential_acceleration * lim.period * 1.01


def test_a_resume_at_rest_that_comes_late_goes_in_after_the_setpoint_read_not_asked_again(robot, butterfly_doc):
    """Held at rest every held row is the same: a resume whose first chunk comes after the reader
    passed the setpoint it was asked after (made late here: its request is held back until the
    reader is 30 setpoints past) goes in right after the one read, numbered that much later
    (``offsets``), instead of being asked again; the motion from there is the resume's, to the
    exact end."""
    rows, held_back = [], []
    with job_feed(robot, butterfly_doc) as (job, feed):
        k, h = hold_at(feed, rows, robot, 1500)
        k = read(feed, rows, k, h.setpoints + 100)
        assert feed.lead(1.0, 20) == 2                       # at rest: any setpoint will do
        real = job.retime
        job.retime = lambda *a, **kw: held_back.append((a, kw))
        asked = feed.retime(k + 2, 1.0)
        k = read(feed, rows, k, 30)                          # past it before it is even planned
        a, kw = held_back[0]
        real(*a, **kw)
        wait_spliced(feed)
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    gen = max(feed.spliced)
    assert feed.retries == 0 and feed.offsets[gen] == feed.spliced[gen] - 1 - asked == 27   # read - asked
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.0])
    first = feed.spliced[gen]
    assert np.all(v[h.index + h.setpoints - 1:first] == 0.0) and v[first + 5] > 0.0


def test_a_problem_found_in_a_renumbered_generation_names_the_setpoint_as_streamed():
    from types import SimpleNamespace

    from nurbs_interp_ros.ros.renumber import shifted, shifted_problem
    exc = shifted_problem(PlanRejected(10, 0.5, "joint2", "joint acceleration beyond configured limit",
                                       30.0, 15.0, "1 kind(s) of violation"), 7)
    assert exc.index == 17 and "setpoint 17" in str(exc) and exc.detail == "1 kind(s) of violation"
    assert exc.joint == "joint2" and exc.value == 30.0 and exc.limit == 15.0
    assert shifted(SimpleNamespace(k0=3, t=np.zeros(2)), 7).k0 == 10


def test_a_resume_prepared_while_held_goes_in_after_the_setpoint_read_when_asked(robot, butterfly_doc):
    """prepare_resume plans the resume from the held rest state while the job holds; its first
    chunk waits (no row is added while held), a re-preparation at another scale supersedes it,
    and a resume at the prepared scale goes in right after the setpoint read, with no new
    request to the planning process; the job ends exactly, every limit kept."""
    rows, asked = [], []
    with job_feed(robot, butterfly_doc) as (job, feed):
        k, h = hold_at(feed, rows, robot, 1500)
        k = read(feed, rows, k, h.setpoints + 20)
        real = job.retime
        job.retime = lambda *a, **kw: (asked.append(a[2]), real(*a, **kw))[1]
        i_first = feed.prepare_resume(1.0)
        ready = feed._ready
        k = read(feed, rows, k, 100)
        i = feed.prepare_resume(0.5)                          # the override changed while held
        k = read(feed, rows, k, 200)
        assert feed._ready == ready and i == i_first == ready and len(asked) == 2
        gen = asked[-1]
        assert feed.retime(k + 2, 0.5) == i and len(asked) == 2   # released: no new request
        wait_spliced(feed)
        assert feed.spliced[gen] == k and feed.offsets[gen] == k - 1 - i and asked[0] not in feed.spliced
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.0])
    assert np.all(v[h.index + h.setpoints - 1:k] == 0.0) and v[k + 5] > 0.0
    assert np.max(v[k + 400:]) <= 0.5 * butterfly_doc.limits.feedrate * butterfly_doc.length_scale_to_m * (1 + 1e-6)


def test_through_the_planning_process_a_prepared_resume_plans_one_chunk_until_it_is_released(robot, butterfly_doc):
    """A prepared resume costs the planning process one chunk while the job holds (it waits for
    the release after it; planning on would run through the whole curve on credit the node
    returns at once); a re-preparation at another scale replaces it; a resume asked at a
    setpoint the streamer has passed while at rest is taken at the next one, not refused."""
    count_chunks, arrived, lock = chunk_counter()
    rows = []
    with remote_feed(butterfly_doc, CFG, count_chunks) as (job, feed):
        k, h = hold_at(feed, rows, robot, 700)
        k = read(feed, rows, k, h.setpoints + 20)
        t0 = time.monotonic()
        feed.prepare_resume(1.0)
        assert feed.prepare_resume(1.0) == feed._ready and len(feed.prepared_gens) == 1   # (no second ask)
        time.sleep(0.4)
        feed.prepare_resume(0.5)
        time.sleep(0.4)
        with lock:
            after = [g for t, g in arrived if t > t0]
        g1, g2 = sorted(feed.prepared_gens)
        assert after.count(g1) <= 1 and after.count(g2) == 1, after       # one chunk each, then waits
        assert feed.retime(feed.start + k - 3, 0.5) == feed._pending["i"]  # released (a passed index)
        wait_spliced(feed)
        assert feed.spliced[g2] == k and g1 not in feed.spliced
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    u, s, v = check_rows(butterfly_doc, robot, rows, [1.0])
    assert np.max(v[k + 400:]) <= 0.5 * butterfly_doc.limits.feedrate * butterfly_doc.length_scale_to_m * (1 + 1e-6)


def test_a_resume_at_rest_asked_at_a_setpoint_already_passed_is_taken_at_the_next(robot, butterfly_doc):
    rows = []
    with job_feed(robot, butterfly_doc) as (job, feed):
        k, h = hold_at(feed, rows, robot, 1500)
        k = read(feed, rows, k, h.setpoints + 50)
        assert feed.retime(k - 3, 1.0) == k              # (the streamer read k - 1 meanwhile)
        wait_spliced(feed)
        read_to_end(feed, rows, k)
    assert feed.trouble is None, feed.trouble
    check_rows(butterfly_doc, robot, rows, [1.0])
