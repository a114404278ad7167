"""``nurbs_bench`` section 9: how fast a feed override / hold reaches the setpoint stream.

The robot pipeline as planner_node runs it (ros.stream_worker: the plan, IK and checks in the
planning process; ros.stream_feed.ChunkFeed in this one), read at 1 kHz as the streamer reads it,
without DDS. At fixed curve setpoints of the butterfly a re-timing is asked for after the setpoint
``reaction_setpoints`` (20) ahead of the reader, as FeedControl does. Per change:

* ``reply_ms``: request -> the planning process confirms the new plan ('retimed'), with its
  ``plan_ms`` (the core re-timing alone);
* ``rows_ms``: request -> the re-timed rows are spliced in (needed within 20 ms; if later, the
  re-timing is asked for again further ahead: ``tries``, ``spliced_after``; the reader never
  waits);
* ``to_server``, ``first_chunk``, ``back`` [ms]: where the time of the re-timing spliced in went
  - the request in the pipe until the planning process read it, its first chunk's IK, checks and
  release after the core plan (``plan_ms``), and that chunk back through the pipe to the splice;
* ``reaction_ms``: request -> the first re-timed row read (published) by the 1 kHz reader: the
  message-to-first-changed-setpoint time.

An override change is made as planner_node makes it where it fits (``by`` node: ros.stream_bridge,
in a thread of its own; ``plan_ms`` its set-up), else through the planning process. The hold
(feed scale 0) is made as planner_node makes it (``by`` node: ros.stream_hold, in a
thread of its own as the node's executor runs it, while the reader reads): ``plan_ms`` is then
its stop's set-up, ``rows_ms`` the time to its first rows; then the resume is prepared while
held (ros.stream_resume), and the resume after it releases it (``by`` process: planned there).
"""
from __future__ import annotations

import threading
import time

__all__ = ["bench_reaction"]

CHANGES = ((900, 0.5), (1700, 1.5), (2400, 0.2), (3000, 1.0), (3600, 0.0), (None, 1.0))
REACTION = 20
SPIN_NS = 200_000             # planner_node's stream.spin (config/planner.yaml)
LIMIT = 30_000                # setpoints: a run that does not end is a failure, not a hang


def _first_of(feed, gen: int):
    later = [g for g in feed.spliced if g >= gen]
    return feed.spliced[min(later)] if later else None


def _hold(feed, waiting, tools, resume_scale: float) -> None:
    """The hold as planner_node's executor makes it (a thread beside the reader), then the resume
    prepared while held (as FeedControl does)."""
    from .ros.stream_hold import hold_in_node

    def started(st):
        waiting.update(gen=st.gen, index=st.index - 1, setup_ms=1e3 * st.setup_s, tries=st.tries)

    def run():
        if hold_in_node(feed, *tools, started) is not None:
            feed.prepare_resume(resume_scale)
    threading.Thread(target=run, daemon=True).start()


def _bridge(feed, waiting, tools, scale: float, fallback) -> None:
    """An override change as planner_node's executor makes it (ros.stream_bridge, a thread beside
    the reader); where no bridge fits, ``fallback()`` re-times through the planning process."""
    from .robot.ik import PenIk
    from .ros.stream_bridge import bridge_in_node
    _, robot, cfg, estimates = tools
    ik = PenIk(robot, cfg.ik)                  # (each bridge its own, as FeedControl makes them)

    def started(st):
        waiting.update(gen=st.gen, index=st.index - 1, setup_ms=1e3 * st.setup_s, tries=st.tries)

    def run():
        if bridge_in_node(feed, ik, robot, cfg, scale, feed.lead(scale, REACTION), estimates, started) is None:
            fallback()
    threading.Thread(target=run, daemon=True).start()


def _run(doc, planner_cfg, robot_cfg, tools, bridge_tools) -> list[dict]:
    from .ros.realtime import sleep_until
    from .ros.stream_feed import ChunkFeed
    from .ros.stream_worker import RemoteStreamJob
    job = RemoteStreamJob(doc, planner_cfg, robot_cfg, doc.limits.period)
    events = []
    job.listener = lambda kind, info: events.append((time.perf_counter(), kind, info))
    feed = ChunkFeed(job, start=0)
    from .ros.stream_bridge import warm_up        # as FeedControl.job_started does
    threading.Thread(target=lambda: feed.wait_rows(60, 5.0) and warm_up(feed, robot_cfg, bridge_tools[3]),
                     daemon=True).start()
    rows, todo, waiting = [], list(CHANGES), None

    def by_process(w, scale, k):
        if (i := feed.retime(k + feed.lead(scale, REACTION), scale)) is not None:   # as FeedControl asks
            w.update(index=i, gen=feed.asked_gen, by="process")
        else:
            w["refused"] = True                    # (nothing to re-time: the next change)
        return w
    t_next = time.perf_counter()
    k = 0
    try:
        while k < len(feed):
            if k > LIMIT:
                raise RuntimeError(f"reaction bench: no end after {LIMIT} setpoints (events {[e[1:] for e in events[-3:]]}, waiting for {waiting}, "
                                   f"to do {todo}, held {feed.held}, spliced {feed.spliced})")
            if waiting is None and todo and ((todo[0][0] is not None and todo[0][0] <= k) or (todo[0][0] is None and feed.held
                                                                   and k >= feed.held_index + 200)):
                _, scale = todo.pop(0)
                t_req = time.perf_counter()
                if scale == 0.0:                 # a hold: made in the node (by a thread of its own)
                    waiting = {"scale": 0.0, "index": None, "t": t_req, "gen": None, "by": "node",
                               "n_events": len(events), "rows": None}
                    _hold(feed, waiting, tools, todo[0][1] if todo else 1.0)
                else:
                    waiting = {"scale": scale, "index": None, "t": t_req, "gen": None, "by": "node",
                               "n_events": len(events), "rows": None}
                    if 0.0 < scale != feed.scale_streamed:  # made in the node where it fits
                        _bridge(feed, waiting, bridge_tools, scale, lambda w=waiting, s=scale, k=k: by_process(w, s, k))
                    else:
                        by_process(waiting, scale, k)
            if waiting is not None and waiting.get("refused"):
                waiting = None
            first = None if waiting is None or waiting["gen"] is None else _first_of(feed, waiting["gen"])
            if first is not None and waiting["rows"] is None:
                waiting["rows"] = time.perf_counter()
            feed.get(k)
            t_next = max(t_next + 1e-3, time.perf_counter() - 0.05)
            sleep_until(int(t_next * 1e9), SPIN_NS)   # as the node's streamer waits (stream.spin)
            if first is not None and k >= first:
                t = time.perf_counter()
                ev = [e for e in events[waiting["n_events"]:] if e[1] == "retimed"]
                w = waiting
                node = w["by"] == "node"
                rows.append({"feed_scale": w["scale"], "by": w["by"], "asked_after": w["index"], "spliced_after": first - 1,
                             "tries": w["tries"] if node else max(feed.spliced) - w["gen"] + 1,
                             "reply_ms": 1e3 * (ev[0][0] - w["t"]) if ev and not node else float("nan"),
                             "plan_ms": w["setup_ms"] if node else 1e3 * ev[0][2].get("plan_s", float("nan")) if ev else float("nan"),
                             "rows_ms": 1e3 * (w["rows"] - w["t"]),
                             **_stages({} if node or w["gen"] in feed.prepared_gens or not feed.retime_timings
                                       else feed.retime_timings[-1]),   # (a prepared resume: planned before)
                             "reaction_ms": 1e3 * (t - w["t"])})
                waiting = None
            k += 1
        if feed.trouble is not None:
            raise RuntimeError(f"reaction bench: the stream failed at curve setpoint {k}: {feed.trouble}")
    finally:
        feed.close()
    return rows


def _stages(timing: dict) -> dict:
    """The spliced re-timing's stages (ros.stream_feed.ChunkFeed.retime_timings) [ms]."""
    return {f"{k}": timing.get(f"{k}_ms", float("nan")) for k in ("to_server", "first_chunk", "back")}


def bench_reaction(quick: bool) -> list[dict]:
    import json
    from pathlib import Path

    from .config import planner_config, read_document
    from .robot.config import load_robot_config
    from .ros.stream_worker import shut_down_servers, warm_up
    import sys
    doc = read_document(json.loads((Path(__file__).resolve().parent / "data" / "butterfly.json").read_text()))
    robot_cfg = load_robot_config()
    warm_up(robot_cfg, planner_config())
    from .robot.ik import PenIk
    from .robot.model import RobotModel
    from .ros import setpoints  # noqa: F401 - imported by planner_node before any hold, as here
    from .ros.stream_hold import SetupEstimate
    robot = RobotModel(robot_cfg.model)
    tools = (PenIk(robot, robot_cfg.ik), robot, robot_cfg, SetupEstimate())
    bridge_tools = (PenIk(robot, robot_cfg.ik), robot, robot_cfg, {False: SetupEstimate(), True: SetupEstimate()})
    interval = sys.getswitchinterval()
    sys.setswitchinterval(2e-4)        # as planner_node runs (ros.planner_node.main)
    try:
        out = []
        for run in range(1 if quick else 3):
            for row in _run(doc, planner_config(), robot_cfg, tools, bridge_tools):
                out.append({"run": run, **row})
        return out
    finally:
        sys.setswitchinterval(interval)
        shut_down_servers()
