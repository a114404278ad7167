"""robot.job.plan_joint_job: the one plan -> joints stage of nurbs_plan --robot and planner_node."""
import json

import numpy as np
import pytest

from nurbs_interp_ros.core.document import DocumentError
from nurbs_interp_ros.robot.config import RobotConfig


def test_offline_cli_and_node_stream_the_same_joint_setpoints(tmp_path, butterfly_path,
                                                              butterfly_doc):
    """nurbs_plan --robot's joints.csv against what planner_node's planning worker and stream
    assembly give for the same document with whole-job planning (stream.windowed_above_s above
    the curve's length; without DDS: the functions the node calls)."""
    from nurbs_interp_ros.cli import plan_main
    from nurbs_interp_ros.config import planner_config
    from nurbs_interp_ros.robot.config import load_robot_config
    from nurbs_interp_ros.robot.ik import PenIk
    from nurbs_interp_ros.robot.model import RobotModel
    from nurbs_interp_ros.robot.pipeline import read_csv
    from nurbs_interp_ros.ros.planner_node import DEFAULTS, plan_stream_job
    from nurbs_interp_ros.ros.setpoints import curve_setpoints

    assert plan_main([str(butterfly_path), "--out", str(tmp_path), "--robot"]) == 0
    js = read_csv(tmp_path / "joints.csv")
    q_cli = np.column_stack([js[f"q{i}"] for i in range(1, 7)])
    pen_cli = np.column_stack([js["x"], js["y"], js["z"]])

    robot_cfg = load_robot_config(DEFAULTS["robot_config"] or None)     # as PlannerNode does
    robot = RobotModel(robot_cfg.model)
    job = plan_stream_job("bf", butterfly_doc, planner_config(method=DEFAULTS["method"]),
                          robot_cfg, robot, PenIk(robot, robot_cfg.ik), windowed_above_s=1e9)
    n_app = 787                                          # any approach length: only an offset
    seq = curve_setpoints(job.joints, start=n_app)
    rows = [seq.get(k) for k in range(n_app, len(seq))]
    q_node = np.array([r[0] for r in rows])
    pen_node = np.array([r[2] for r in rows])
    feed = np.array([r[3] for r in rows])

    assert q_node.shape == q_cli.shape == (4851, 6)
    np.testing.assert_array_equal(q_node, q_cli)         # the same IK, bit for bit
    np.testing.assert_array_equal(pen_node, pen_cli)
    np.testing.assert_array_equal(job.joints.t, js["t"])
    # the streamed velocities are the central differences of those joints, at rest at both ends
    qd = np.array([r[1] for r in rows])
    np.testing.assert_allclose(qd[1:-1], (q_cli[2:] - q_cli[:-2]) / 2e-3, rtol=0, atol=1e-12)
    assert not qd[0].any() and not qd[-1].any()
    # the feed rows are samples.csv's u, s, v, a, j in SI
    smp = np.loadtxt(tmp_path / "samples.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(feed, np.column_stack([smp[:, 1], smp[:, 5:] * 1e-3]),
                               rtol=1e-15, atol=0)
    summ = json.loads((tmp_path / "summary.json").read_text())
    assert summ["robot"]["setpoints"] == len(q_node)


def test_the_default_windowed_node_stream_matches_the_offline_plan(tmp_path, butterfly_path,
                                                                   butterfly_doc):
    """With the default (every curve planned as it streams) the node's setpoints are the whole
    plan's up to its time stretch (< one period over the job): the same count, the same last
    setpoint (C(1)), and every pen target within V x T of the offline one."""
    from nurbs_interp_ros.cli import plan_main
    from nurbs_interp_ros.config import planner_config
    from nurbs_interp_ros.robot.config import load_robot_config
    from nurbs_interp_ros.robot.pipeline import read_csv
    from nurbs_interp_ros.ros.planner_node import DEFAULTS, plan_stream_job
    from nurbs_interp_ros.ros.stream_feed import ChunkFeed

    assert DEFAULTS["stream.windowed_above_s"] == 0.0
    assert plan_main([str(butterfly_path), "--out", str(tmp_path), "--robot"]) == 0
    js = read_csv(tmp_path / "joints.csv")
    q_cli = np.column_stack([js[f"q{i}"] for i in range(1, 7)])
    pen_cli = np.column_stack([js["x"], js["y"], js["z"]])
    robot_cfg = load_robot_config(DEFAULTS["robot_config"] or None)
    job = plan_stream_job("bf", butterfly_doc, planner_config(method=DEFAULTS["method"]), robot_cfg,
                          None, None, DEFAULTS["stream.windowed_above_s"])
    assert job.joints is None and job.stream is not None          # windowed, in its process
    feed = ChunkFeed(job.stream, start=0)
    try:
        rows = []
        while True:
            try:
                rows.append(feed.get(len(rows)))
            except IndexError:
                break
    finally:
        feed.close()
    q_node = np.array([r[0] for r in rows])
    pen_node = np.array([r[2] for r in rows])
    assert q_node.shape == q_cli.shape
    vt = butterfly_doc.limits.feedrate * butterfly_doc.limits.period * 1e-3     # V T [m]
    assert np.max(np.linalg.norm(pen_node - pen_cli, axis=1)) <= vt
    assert rows[-1][3][0] == 1.0 and np.max(np.abs(q_node[-1] - q_cli[-1])) < 1e-9


def _doc_with_period(butterfly_path, period):
    from nurbs_interp_ros.config import read_document
    raw = json.loads(butterfly_path.read_text())
    raw["limits"]["period"] = period
    return raw, read_document(json.dumps(raw))


def test_period_is_checked_before_planning(monkeypatch, butterfly_path):
    from nurbs_interp_ros.robot import job as job_mod
    _, doc = _doc_with_period(butterfly_path, 0.002)

    def no_planning(*_a, **_k):
        raise AssertionError("planned although the period was wrong")
    monkeypatch.setattr(job_mod, "plan_curve", no_planning)
    with pytest.raises(DocumentError) as exc:
        job_mod.plan_joint_job(doc, None, RobotConfig())
    assert exc.value.field == "limits.period" and "0.001 s" in str(exc.value)
    assert "got 0.002" in str(exc.value)
    assert isinstance(exc.value, job_mod.REJECTIONS)


def test_cli_robot_with_a_wrong_period_exits_2_and_writes_nothing(tmp_path, butterfly_path,
                                                                   capsys):
    from nurbs_interp_ros.cli import plan_main
    raw, _ = _doc_with_period(butterfly_path, 0.002)
    src = tmp_path / "slow.json"
    src.write_text(json.dumps(raw))
    out = tmp_path / "out"
    assert plan_main([str(src), "--out", str(out), "--robot"]) == 2
    assert "limits.period:" in capsys.readouterr().err
    assert not out.exists()
    assert plan_main([str(src), "--out", str(out)]) == 0      # without the robot: any period


def test_cli_robot_rejection_keeps_the_plan_outputs(tmp_path):
    from nurbs_interp_ros.cli import plan_main
    from nurbs_interp_ros.robot.synthetic import line_document
    src = tmp_path / "far.json"
    src.write_text(json.dumps(line_document((500.0, 30.0), (1300.0, 30.0)).to_dict()))
    out = tmp_path / "out"
    assert plan_main([str(src), "--out", str(out), "--robot"]) == 5
    summ = json.loads((out / "summary.json").read_text())
    assert summ["u_end"] == 1.0 and summ["robot"]["rejected"]["message"].startswith(
        "plan rejected")
    assert (out / "samples.csv").exists() and not (out / "joints.csv").exists()
