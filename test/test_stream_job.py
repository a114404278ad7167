"""A windowed job as the streamer reads it (robot.stream_job + ros.stream_feed, no DDS): the
start-up check rejects before motion what it can see, the feed hands over every setpoint with the
whole-job semantics (central-difference qd, feed rows), and a problem found ahead leaves room for
the jerk-limited stop along the path before it."""
import numpy as np
import pytest

from nurbs_interp_ros.config import planner_config, read_document
from nurbs_interp_ros.core.plan import PlannerConfig
from nurbs_interp_ros.core.long_curves import curvature_samples_for
from nurbs_interp_ros.robot.config import load_robot_config
from nurbs_interp_ros.robot.ik import PenIk, PlanRejected
from nurbs_interp_ros.robot.model import RobotModel
from nurbs_interp_ros.robot.stream_job import FIRST_CHUNK, start_stream_job, wants_windowed
from nurbs_interp_ros.robot.synthetic import line_document
from nurbs_interp_ros.ros.setpoints import PathStop
from nurbs_interp_ros.ros.stream_feed import ChunkFeed

from conftest import RecordingLog, butterfly_chain

CFG = load_robot_config()


@pytest.fixture(scope="module")
def robot():
    return RobotModel(CFG.model)


@pytest.fixture(scope="module")
def chain():
    doc = read_document(butterfly_chain(2))
    return doc, PlannerConfig(curvature_samples=curvature_samples_for(2))


def drain(feed, start):
    rows, k = [], start
    while True:
        try:
            rows.append(feed.get(k))
        except IndexError:
            return rows
        k += 1


def test_short_curves_stay_whole_long_ones_stream_as_planned(butterfly_doc, chain):
    assert not wants_windowed(butterfly_doc, 6.0)
    assert wants_windowed(chain[0], 6.0)


def test_the_feed_hands_over_every_setpoint_as_whole_job_would(robot, chain):
    doc, cfg = chain
    job = start_stream_job(doc, cfg, CFG, period=1e-3, robot=robot, ik=PenIk(robot, CFG.ik))
    assert len(job.first) == job.planner.la.first_chunk_samples == FIRST_CHUNK and job.first.k0 == 0
    feed = ChunkFeed(job, start=7)
    rows = drain(feed, 7)
    feed.close()
    assert feed.done and feed.problem is None and feed.error is None
    q = np.array([r[0] for r in rows])
    qd = np.array([r[1] for r in rows])
    fr = np.array([r[3] for r in rows])
    assert len(rows) == round(job.planner.duration * 1000) + 1 and len(feed) == 7 + len(rows)
    qp = np.vstack([q[:1], q, q[-1:]])
    ref = (qp[2:] - qp[:-2]) / 2e-3
    ref[0] = ref[-1] = 0.0
    assert np.array_equal(qd, ref)
    assert fr[0, 0] == 0.0 and fr[-1, 0] == 1.0 and fr[-1, 2] == 0.0
    assert np.all(np.diff(fr[:, 1]) >= 0) and fr[-1, 1] == pytest.approx(job.planner.total_length * 1e-3)
    pen = np.array([r[2] for r in rows])
    assert np.abs(robot.pen_positions(q) - pen).max() < 1e-8


def test_what_the_start_up_check_sees_is_rejected_before_motion(robot, chain):
    doc, cfg = chain
    far = line_document((3000.0, 30.0), (3100.0, 30.0))     # out of reach from the first setpoint
    with pytest.raises(PlanRejected, match="unreachable") as ei:
        start_stream_job(far, planner_config(), CFG, period=1e-3, robot=robot, ik=PenIk(robot, CFG.ik))
    assert ei.value.index == 0
    slow = CFG.replace(limits={"velocity_scale": 0.01})      # broken a few setpoints in
    with pytest.raises(PlanRejected, match="velocity") as ei:
        start_stream_job(doc, cfg, slow, period=1e-3, robot=robot, ik=PenIk(robot, slow.ik))
    assert 0 < ei.value.index < 500


def test_a_problem_ahead_leaves_room_for_a_stop_along_the_path(robot, chain):
    doc, cfg = chain
    free = start_stream_job(doc, cfg, CFG, period=1e-3, robot=robot, ik=PenIk(robot, CFG.ik))
    q = np.concatenate([c.q for c in free.chunks()])
    late = 6000                                            # a tighter q1 limit first crossed late
    side = "upper" if (q[late:, 0] > q[:late, 0].max()).any() else "lower"
    bound = q[:late, 0].max() + 1e-9 if side == "upper" else q[:late, 0].min() - 1e-9
    lim = [7.0] * 6 if side == "upper" else [-7.0] * 6
    lim[0] = bound
    cfg_tight = CFG.replace(limits={f"position_{side}": lim})
    job = start_stream_job(doc, cfg, cfg_tight, period=1e-3, robot=robot, ik=PenIk(robot, cfg_tight.ik))
    feed = ChunkFeed(job, start=0)
    rows = drain(feed, 0)
    feed.close()
    exc = feed.problem
    assert isinstance(exc, PlanRejected) and exc.index >= late and exc.joint == robot.joint_names[0]
    assert len(rows) <= exc.index - 250         # the stop from the last row plus the 0.25 s margin
    # the stop along the path from the last setpoint handed over, as the node builds it
    u0, s0_m, v0_m, a0_m = rows[-1][3][:4]
    s0, v0, a0 = s0_m / job.scale, v0_m / job.scale, a0_m / job.scale
    table = feed.local_table(u0, s0)
    stop = PathStop(job, table, PenIk(robot, cfg_tight.ik), cfg_tight.placement, len(rows), s0, v0, a0, rows[-1][0])
    assert stop.fits() and stop.n > 0
    qs = np.array([stop.get(k)[0] for k in range(len(rows), len(stop))])
    assert np.all(qs[:, 0] <= bound) if side == "upper" else np.all(qs[:, 0] >= bound)
    assert stop.s_end - s0 <= job.horizon.distance


def test_planned_in_a_process_of_its_own_the_job_is_the_same(robot, chain):
    from nurbs_interp_ros.ros.stream_worker import RemoteStreamJob
    doc, cfg = chain
    local = start_stream_job(doc, cfg, CFG, period=1e-3, robot=robot, ik=PenIk(robot, CFG.ik))
    q_local = np.concatenate([c.q for c in local.chunks()])
    remote = RemoteStreamJob(doc, cfg, CFG, 1e-3)
    try:
        q_remote = np.concatenate([c.q for c in remote.chunks()])
        assert np.array_equal(q_remote, q_local)
        assert remote.done_status()["duration"] == local.planner.duration
        assert remote.accepted_status()["horizon_setpoints"] == local.horizon.setpoints
    finally:
        remote.close()
    slow = CFG.replace(limits={"velocity_scale": 0.01})      # refused by the start-up check
    with pytest.raises(PlanRejected, match="velocity") as ei:
        RemoteStreamJob(doc, cfg, slow, 1e-3)
    assert 0 < ei.value.index < 500 and ei.value.joint in robot.joint_names
    far = line_document((3000.0, 30.0), (3100.0, 30.0))
    with pytest.raises(PlanRejected, match="unreachable"):
        RemoteStreamJob(far, planner_config(), CFG, 1e-3)


def test_the_planning_process_serves_job_after_job_and_a_stopped_job_leaks_nothing(robot, chain):
    """One server process plans every job (no process start per job); a job stopped after its
    first chunks leaves none of its messages to the next; a server that died is replaced."""
    import os
    import signal

    from nurbs_interp_ros.ros import stream_worker as sw
    doc, cfg = chain
    local = start_stream_job(doc, cfg, CFG, period=1e-3, robot=robot, ik=PenIk(robot, CFG.ik))
    q_local = np.concatenate([c.q for c in local.chunks()])
    sw.shut_down_servers()
    server = sw.warm_up(CFG, cfg)              # with its warm-up plan (of the butterfly)
    assert server is not None and server.warm_up_problem is None, server.warm_up_problem
    first = sw.RemoteStreamJob(doc, cfg, CFG, 1e-3)
    pid = first._server.proc.pid
    assert pid == server.proc.pid              # the warmed-up server, its plan as without it:
    assert np.array_equal(first.first.q, q_local[:len(first.first)])
    it = first.chunks()
    next(it), next(it)                         # two chunks taken, more on their way (credit 3)
    first.close()
    second = sw.RemoteStreamJob(doc, cfg, CFG, 1e-3)
    try:
        assert second._server.proc.pid == pid and second.number == first.number + 1
        assert np.array_equal(np.concatenate([c.q for c in second.chunks()]), q_local)
    finally:
        second.close()
    os.kill(pid, signal.SIGKILL)               # the server dies between jobs
    sw._SERVERS[0].proc.join(timeout=10)
    third = sw.RemoteStreamJob(doc, cfg, CFG, 1e-3)
    try:
        assert third._server.proc.pid != pid
        assert np.array_equal(third.first.q, q_local[:len(third.first)])
    finally:
        third.close()
        sw.shut_down_servers()


def test_a_failed_warm_up_plan_is_reported_and_the_server_still_serves(chain):
    from nurbs_interp_ros.ros import stream_worker as sw
    doc, cfg = chain
    sw.shut_down_servers()
    try:
        log = RecordingLog()
        server = sw.warm_up(CFG, "not a planner config", log)
        assert server is not None and set(server.warm_up_problem) == {"error"}, server.warm_up_problem
        text = server.warm_up_problem["error"]
        assert "Traceback" in text and "AttributeError" in text
        assert log.lines == [("error", "windowed planner: the warm-up plan failed (a bug; the first job "
                                    f"will be slower):\n{text}")]
        job = sw.RemoteStreamJob(doc, cfg, CFG, 1e-3)
        try:
            assert job._server is server and len(job.first) > 0
        finally:
            job.close()
    finally:
        sw.shut_down_servers()


def test_a_warm_up_plan_the_robot_cannot_reach_is_a_warning_not_a_bug(chain):
    from nurbs_interp_ros.ros import stream_worker as sw
    doc, cfg = chain
    slow = CFG.replace(limits={"velocity_scale": 0.01})      # the butterfly refused by the start-up check
    sw.shut_down_servers()
    log = RecordingLog()
    try:
        server = sw.warm_up(slow, cfg, log)
        assert server is not None and set(server.warm_up_problem) == {"rejected"}, server.warm_up_problem
        assert "PlanRejected" in server.warm_up_problem["rejected"]
        assert [kind for kind, _ in log.lines] == ["warning"] and "does not suit" in log.lines[0][1]
    finally:
        sw.shut_down_servers()


def test_a_server_that_dies_during_a_job_fails_it_with_the_reason(chain):
    import os
    import signal

    from nurbs_interp_ros.ros import stream_worker as sw
    doc, cfg = chain
    job = sw.RemoteStreamJob(doc, cfg, CFG, 1e-3, credit=1)
    try:
        it = job.chunks()
        next(it)
        os.kill(job._server.proc.pid, signal.SIGKILL)
        with pytest.raises(RuntimeError, match="ended unexpectedly"):
            for _ in it:
                pass
    finally:
        job.close()
        sw.shut_down_servers()


def test_a_job_shares_one_piece_cache_with_its_retimings(robot, butterfly_doc):
    """The first plan fills the job's PieceCache; a re-timing plans on the pieces it holds."""
    from nurbs_interp_ros.core.curve_pieces import PieceCache
    job = start_stream_job(butterfly_doc, planner_config(), CFG, period=1e-3, robot=robot, ik=PenIk(robot, CFG.ik))
    try:
        chunks = job.chunks(until_done=False)
        for _ in range(5):
            next(chunks)
        assert isinstance(job.pieces, PieceCache) and job.planner.cursor.cache is job.pieces and len(job.pieces) >= 1
        i = job.last_handed_on() - 10
        assert job.pieces.piece_at(job._sample(i)[0][0]) is not None
        job.retime(i, 0.5)
        chunk = next(chunks)
        assert chunk.k0 == i + 1 and job.planner.cursor.cache is job.pieces
        assert job.planner.chain.pieces
        for p in job.planner.chain.pieces:
            stored = job.pieces.get(p.i0)
            assert stored is not None and stored.table is p.table and stored.s_a == p.s_a
    finally:
        job.close()


class _CountingSource:
    """The planner's sample chunks, counted as the joint stream takes them."""

    def __init__(self, source):
        self.source, self.taken = source, 0

    def __iter__(self):
        for sc in self.source:
            self.taken += 1
            yield sc


def _retimed_rows(robot, doc, split: bool, monkeypatch, scale: float, n_rows: int):
    """(first re-timed chunk, sample chunks the stream took for it, q of the first n_rows re-timed
    setpoints) of the butterfly re-timed 300 setpoints behind its planning position."""
    from nurbs_interp_ros.robot.stream_ik import JointStream
    from nurbs_interp_ros.robot.stream_job import RETIME_FIRST_CHUNK
    if not split:
        monkeypatch.setattr(JointStream, "_split_first", lambda self, pending: None)
    job = start_stream_job(doc, planner_config(), CFG, period=1e-3, robot=robot, ik=PenIk(robot, CFG.ik))
    try:
        chunks = job.chunks(until_done=False)
        for _ in range(12):
            next(chunks)
        i = job.last_handed_on() - 300
        job.retime(i, scale)
        counter = _CountingSource(job.stream.source)
        job.stream.source = counter               # (read when the stream's generator starts)
        first = next(chunks)
        taken = counter.taken
        rows = [first.q]
        while sum(len(r) for r in rows) < n_rows:
            rows.append(next(chunks).q)
        assert first.k0 == i + 1 and RETIME_FIRST_CHUNK > 1
        return first, taken, np.concatenate(rows)[:n_rows]
    finally:
        monkeypatch.undo()
        job.close()


@pytest.mark.parametrize("scale", [0.5, 1.5])
def test_a_retimed_plan_goes_out_before_its_second_chunk_is_planned(robot, butterfly_doc, monkeypatch, scale):
    """On path the running plan checked, the re-timed plan's first chunk goes out without its last
    setpoint (whose acceleration check needs the next chunk), after one sample chunk's IK; the
    setpoints are the same as when it waits for the next chunk, bit for bit."""
    from nurbs_interp_ros.robot.stream_job import RETIME_FIRST_CHUNK
    first, taken, q = _retimed_rows(robot, butterfly_doc, True, monkeypatch, scale, 400)
    whole, taken_whole, q_whole = _retimed_rows(robot, butterfly_doc, False, monkeypatch, scale, 400)
    assert len(first) == RETIME_FIRST_CHUNK - 1 and taken == 1
    assert len(whole) == RETIME_FIRST_CHUNK and taken_whole == 2
    assert np.array_equal(q, q_whole)
