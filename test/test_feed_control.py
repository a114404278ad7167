"""FeedControl (planner_node's feed_override / feed_hold) on the robot pipeline in this process,
read as the streamer reads it, without DDS: an override change made by the node's bridge is
reported as such (``override`` with ``by`` node, its reaction in the terminal status's
retimings); a bridge whose re-timing never comes ends at rest and is reported (``holding`` by
bridge, ``held``); feed_hold false resumes it, and the job ends at u = 1 with every limit kept."""
import logging
import time
import types

import numpy as np
import pytest

from nurbs_interp_ros.robot.ik import PenIk
from nurbs_interp_ros.ros.feed_control import FeedControl
from test_stream_bridge import limits_at_every_row
from test_stream_override import CFG, check_rows, job_feed, robot, wait_rows  # noqa: F401

pytestmark = pytest.mark.pinocchio


class Node:
    """The streamer's side of planner_node: statuses, the running job, a reader at ~1 kHz."""

    def __init__(self, robot, job, feed):
        self.statuses, self.k = [], 0
        self.feed, self.job = feed, job
        self.ctl = FeedControl(self.status, lambda: ("j", self.feed, self.k), 1.5, 1.0, 20,
                               logging.getLogger("test_feed_control"),
                               tools=lambda: (PenIk(robot, CFG.ik), robot, CFG))
        self.ctl.job_started("j", job, feed, 0)
        self.rows = []

    def status(self, job, state, **fields):
        self.statuses.append({"job": job, "state": state, **fields})

    def read(self, n, pace=0.001):
        for _ in range(n):
            if self.k >= len(self.feed):
                return False
            row = self.feed.get(self.k)
            self.rows.append(row)
            self.ctl.streamed("j", self.feed, self.k, row[3])
            self.k += 1
            time.sleep(pace)
        return True

    def states(self, name):
        return [s for s in self.statuses if s["state"] == name]

    def override_at(self, k: int, value: float) -> dict:
        """Read up to curve setpoint k (300 more planned), send feed_override ``value``: its one
        ``override`` status, made by the node."""
        self.read(k - self.k, pace=0.0)
        wait_rows(self.feed, k + 300)
        self.ctl.on_override(types.SimpleNamespace(data=value))
        (ov,) = self.states("override")
        assert ov["by"] == "node" and ov["override"] == value and ov["index"] > k
        return ov


def test_a_lower_override_is_reported_as_made_by_the_node_with_its_reaction(robot, butterfly_doc):
    with job_feed(robot, butterfly_doc) as (job, feed):
        node = Node(robot, job, feed)
        ov = node.override_at(800, 0.5)
        assert ov["bridge_speed"] == pytest.approx(0.5 * butterfly_doc.limits.feedrate * butterfly_doc.length_scale_to_m)
        while node.read(200):
            pass
        reactions = node.ctl.job_ended()
    assert feed.trouble is None, feed.trouble
    assert [r["by"] for r in reactions] == ["node"] and reactions[0]["spliced_at"] == ov["index"] - 1
    assert 0.0 < reactions[0]["reaction_ms"] and node.states("override_refused") == []
    check_rows(butterfly_doc, robot, node.rows, [1.0])
    limits_at_every_row(butterfly_doc, node.rows)


def test_a_bridge_whose_re_timing_never_comes_holds_and_is_resumed_by_feed_hold_false(robot, butterfly_doc):
    with job_feed(robot, butterfly_doc) as (job, feed):
        node = Node(robot, job, feed)
        real, asked = job.retime, []
        job.retime = lambda *a, **kw: asked.append(a)            # the planning process never answers
        node.override_at(1200, 0.4)
        while not node.states("held"):
            assert node.read(1, pace=0.0)
        (holding,) = node.states("holding")
        assert holding["by"] == "bridge" and "did not come" in holding["reason"] and node.ctl.hold
        assert len(asked) == 1
        # what the bridge asked for, in the status: its one ask, after the row the stream was at
        assert [a["index"] for a in holding["asks"]] == [asked[0][0]] and holding["asks"][0]["ahead"] > 0
        node.read(100, pace=0.0)
        job.retime = real
        node.ctl.on_hold(types.SimpleNamespace(data=False))
        assert node.states("resumed") and not node.ctl.hold
        while node.read(200):
            pass
    assert feed.trouble is None, feed.trouble
    u, s, v = check_rows(butterfly_doc, robot, node.rows, [1.0])
    limits_at_every_row(butterfly_doc, node.rows)
    assert not feed.held                                       # resumed: it ended at u = 1 (check_rows)
    assert np.count_nonzero((v == 0.0) & (u > 0.0) & (u < 1.0)) >= 100   # at rest on the way, held


def test_feed_override_0_is_a_stop_made_in_the_node_and_a_later_override_resumes(robot, butterfly_doc):
    """feed_override 0 stops the job on its path as a hold made in the node does (``override``
    by node, with its stop's length); it is no feed hold: the next override > 0 resumes it."""
    with job_feed(robot, butterfly_doc) as (job, feed):
        node = Node(robot, job, feed)
        ov = node.override_at(900, 0.0)
        assert ov["stop_setpoints"] > 0
        assert not node.ctl.hold and node.states("holding") == []
        while not (feed.held and node.k > feed.held_index + 50):
            assert node.read(1, pace=0.0)
        node.ctl.on_override(types.SimpleNamespace(data=0.7))
        while node.read(200):
            pass
        reactions = node.ctl.job_ended()
    assert feed.trouble is None, feed.trouble
    assert reactions[0]["by"] == "node" and reactions[0]["spliced_at"] == ov["index"] - 1
    u, s, v = check_rows(butterfly_doc, robot, node.rows, [1.0])
    limits_at_every_row(butterfly_doc, node.rows)
    assert np.count_nonzero((v == 0.0) & (u > 0.0) & (u < 1.0)) >= 50      # at rest on the way
