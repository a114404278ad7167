"""planner_node with whole-job planning (``stream.windowed_above_s`` above the curve's length:
plan, IK and checks of the whole curve before motion, as before windowed planning became the
default): the butterfly streams every setpoint, 'accepted' carries the plan's figures, and a
cancel stops along the path within the limits (ros.setpoints.make_stop on the whole plan)."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest

from test_nodes_e2e import BUTTERFLY, TERMINAL, check_cancel_mid_curve, running_system

pytestmark = pytest.mark.pinocchio


@pytest.fixture(scope="module")
def whole():
    with running_system(["-p", "stream.windowed_above_s:=1.0e9"]) as s:
        yield s


def test_butterfly_planned_whole_streams_every_setpoint(whole):
    from nurbs_interp_ros.config import load_document
    from nurbs_interp_ros.core.plan import plan_curve
    col, _, _ = whole
    s0, k0, _ = col.mark()
    col.send(col.pub_curve, BUTTERFLY.read_text())
    done = col.wait_status("butterfly", TERMINAL, s0, 60)
    time.sleep(0.3)
    with col.lock:
        seq = [s for s in col.status[s0:] if s["job"] == "butterfly"]
        n_sps = len(col.setpoints) - k0
    assert [s["state"] for s in seq] == ["accepted", "started", "done"], seq
    acc, started, _ = seq
    plan = plan_curve(load_document(BUTTERFLY))
    assert acc["blocks"] == len(plan.blocks) and acc["duration"] == plan.duration
    assert acc["length"] == pytest.approx(plan.total_length * 1e-3, rel=1e-12)
    assert not started["windowed"] and started["curve_setpoints"] == len(plan.samples.t)
    assert n_sps == started["approach_setpoints"] + started["curve_setpoints"] == done["setpoints"]
    assert done["u_end"] == 1.0 and done["contour_error_max_mm"] <= 0.05, done
    print("\nwhole-job butterfly:", json.dumps({k: done[k] for k in ("setpoints", "contour_error_max_mm")}),
          "latency", json.dumps(started["latency"]))


def test_cancel_of_a_whole_job_stops_along_the_path_within_limits(whole):
    started, fin = check_cancel_mid_curve(whole[0], "bf-cancel-whole")
    assert not started["windowed"] and np.isfinite(fin["setpoints"])
