"""Feed override and feed hold of the running job (planner_node's ``feed_override`` and
``feed_hold`` topics), as on a CNC control.

``feed_override`` (std_msgs/Float64): the feed cap as a fraction of the document's feedrate,
0 .. ``override.max``; it holds for the running job and every later one (a knob, not a per-job
setting). ``feed_hold`` (std_msgs/Bool): true stops the running job on its path (jerk-limited,
the job stays alive, ``held`` with u and s); false resumes it from there at the current override.
A hold is made by the node itself at once (ros.stream_hold: the stop along the path from a few
setpoints ahead of the stream), and so are feed_override 0 (the same stop, no feed hold: a later
override resumes it) and an override change where its bridge fits (ros.stream_bridge: the
velocity change to the new cap from there, which the planning process's re-timing takes over);
a hold it cannot make there (within a stop's horizon of the curve's end), a resume and an
override change without a bridge re-time the running windowed job
(ros.stream_feed.ChunkFeed.retime: the planning process plans the rest again from a setpoint
ahead of the stream, at least ``override.reaction_setpoints``). Tangential acceleration, jerk, centripetal acceleration and chord error keep the
document's limits through every change; a joint velocity or acceleration problem found ahead of
an override above 1 lowers it (``override_capped``, with the reason) instead of failing the job.

planner_status events (not terminal): ``override`` (the change reached the planning process:
``override``, ``requested``, ``index`` and ``u`` where it was asked to apply - a resume at rest
goes in when it comes, ``retimings[].spliced_at`` -, ``plan_s``), ``override_capped``,
``override_refused`` (a bad value, or nothing to apply it to: ``reason``; the job goes on),
``holding`` (made in the node: ``by``, ``index``, ``stop_setpoints``, ``lead``, ``setup_ms``,
``tries``; ``by`` bridge: an override's bridge ended at rest, its re-timing never came) /
``held`` (u, s [m]) / ``resumed``. An override made in the node says ``by`` node, with
``index`` (its first changed setpoint), ``change_setpoints``, ``ask_index``, ``lead``, ``setup_ms``,
``bridge_speed`` (the speed its change goes to [m/s]: part of the way to a higher cap where the
curvature ahead leaves no room for more; the planning process's re-timing goes on to the cap). Every re-timing's reaction (message to the
first changed setpoint published) is in the job's terminal status (``retimings``).
"""
from __future__ import annotations

import math
import threading
import time

__all__ = ["FeedControl"]


class FeedControl:
    """The override and hold state of a planner node and their application to its running job.

    ``status(job, state, **fields)`` publishes planner_status; ``running()`` gives (job id,
    ChunkFeed or None, the stream index about to be published) of the running job."""

    def __init__(self, status, running, maximum: float, initial: float, reaction_setpoints: int, log,
                 tools=None):
        if not (math.isfinite(maximum) and maximum >= 0.0):
            raise ValueError(f"override.max: must be a finite number >= 0, got {maximum!r}")
        self.status, self.running, self.maximum, self.log = status, running, float(maximum), log
        self.tools, self._hold_ik = tools, None   # () -> (PenIk, RobotModel, RobotConfig): a hold in the node
        self._bridge_gen = None                   # the feed generation of the latest override bridge's rows
        self.reaction = int(reaction_setpoints)
        if self.reaction < 1:
            raise ValueError(f"override.reaction_setpoints: must be >= 1, got {reaction_setpoints!r}")
        self.override = self._valid(initial, "override.initial")
        self.hold = False
        self._announce: set[int] = set()  # generations asked for by a message, not yet announced
        self.approach_hold = None          # a hold came in the approach (None: none in this job)
        self.curve_start = 0
        self._lock = threading.Lock()
        self.pending: dict[int, dict] = {}       # curve index -> the re-timing waiting to be streamed
        self.reactions: list[dict] = []          # this job's re-timings, as streamed

    def _valid(self, value, name="feed_override") -> float:
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: must be a number, got {value!r}") from None
        if math.isnan(x):
            raise ValueError(f"{name}: must be a number, got NaN")
        if x < 0.0:
            raise ValueError(f"{name}: must be >= 0 (0 is a hold), got {x:g}")
        if x > self.maximum:
            raise ValueError(f"{name}: must be <= override.max = {self.maximum:g}, got {x:g}")
        return x

    # -- messages ----------------------------------------------------------------------------------
    def on_override(self, msg) -> None:
        t_msg = time.perf_counter()
        job, feed, k = self.running()
        try:
            value = self._valid(msg.data)
        except ValueError as exc:
            self.status(job, "override_refused", reason=str(exc), requested=_plain(msg.data))
            return
        self.override = value
        if job is None or self.hold:
            self.log.info(f"feed override {value:g}" + (" (held: applies on resume)" if self.hold else ""))
            if self.hold and feed is not None and value > 0.0:
                feed.prepare_resume(value)     # the resume planned ahead at the new value
            return
        if feed is not None and self.tools is not None and value != feed.scale_streamed and (
                self._hold_in_node(job, feed, t_msg, override=True) if value == 0.0
                else self._bridge_in_node(job, feed, value, t_msg)):
            return
        self._apply(job, feed, k, value, "override", t_msg)

    def on_hold(self, msg) -> None:
        t_msg = time.perf_counter()
        job, feed, k = self.running()
        hold = bool(msg.data)
        if hold == self.hold:
            return
        if job is None:
            self.status(None, "override_refused", reason=f"feed_hold {hold}: no job running")
            return
        if self.approach_hold or (hold and self.approach_hold is None and k + self.reaction <= self.curve_start):
            self.approach_hold = True
            self.hold = hold                           # in the approach: joint space (in_approach)
            self.status(job, "holding" if hold else "resumed", override=self.override, approach=True)
            return
        if hold and feed is not None and feed.held and not feed.trouble:
            self.hold = True                           # at rest already (feed_override 0): held there
            self.status(job, "holding", override=self.override, by="node", at_rest=True)
            return
        if hold and feed is not None and self.tools is not None and self._hold_in_node(job, feed, t_msg):
            return
        if self._apply(job, feed, k, 0.0 if hold else self.override, "hold" if hold else "resume", t_msg):
            self.hold = hold
            self.status(job, "holding" if hold else "resumed", override=self.override)

    def _hold_in_node(self, job, feed, t_msg: float, override: bool = False) -> bool:
        """The hold as the node makes it, at once (ros.stream_hold); False where it cannot (a stop
        that would pass the curve's end: the planning process's hold ends the job there).
        ``override``: the stop of feed_override 0 (no feed hold: a later override resumes it)."""
        from .stream_hold import hold_in_node
        ik, robot, cfg = self._hold_tools()

        def started(start):                # (before the stop's first setpoint can go out)
            with self._lock:               # a re-timing asked for before is superseded by the hold
                self.pending = {start.gen: {"kind": "override" if override else "hold", "requested": 0.0,
                                            "index": start.index - 1, "t_msg": t_msg, "by": "node"}}
                self._announce.clear()
            self.hold = self.hold or not override
        start = hold_in_node(feed, ik, robot, cfg, self._hold_setup, started)
        if start is None:
            return False
        fields = dict(index=start.index, by="node", stop_setpoints=start.setpoints, lead=start.lead,
                      setup_ms=round(start.setup_s * 1e3, 3), tries=start.tries)
        if override:
            self.status(job, "override", override=0.0, requested=0.0, **fields)
            return True
        if self.override > 0.0:            # the resume, planned while the job holds (ros.stream_resume)
            feed.prepare_resume(self.override)
        self.status(job, "holding", override=self.override, **fields)
        return True

    def _bridge_in_node(self, job, feed, value: float, t_msg: float) -> bool:
        """An override change as the node makes it, at once (ros.stream_bridge); False where no
        bridge fits (the planning process re-times instead)."""
        from .stream_bridge import bridge_in_node
        self._hold_tools()

        def started(start):
            with self._lock:               # a re-timing asked for before is superseded
                self.pending = {start.gen: {"kind": "override", "requested": value, "index": start.index - 1,
                                            "t_msg": t_msg, "by": "node"}}
                self._announce.clear()
        from nurbs_interp_ros.robot.ik import PenIk
        _, robot, cfg = self.tools()
        made = bridge_in_node(feed, PenIk(robot, cfg.ik), robot, cfg, value,   # (an IK of its own: 38 us)
                              feed.lead(value, self.reaction), self._bridge_setup, started)
        if made is None:
            return False
        start, thread = made
        self._bridge_gen = start.gen
        if thread is None:                 # its first batch failed a check: the job stops on its path
            return True
        with self._lock:                   # (its first batch is out: the rest on its thread)
            if start.gen in self.pending:
                self.pending[start.gen]["first_out_ms"] = round((time.perf_counter() - t_msg) * 1e3, 3)
        self.status(job, "override", override=value, requested=value, index=start.index, u=start.u,
                    by="node", change_setpoints=start.setpoints, ask_index=start.ask_index,
                    bridge_speed=start.v_to * feed.job.scale,
                    lead=start.lead, setup_ms=round(start.setup_s * 1e3, 3), tries=start.tries)
        return True

    def _warm(self, warm_up, feed) -> None:
        try:
            feed.wait_rows(60, timeout=5.0)
            warm_up(feed, self.tools()[2], self._bridge_setup)
        except Exception as exc:  # noqa: BLE001 - only the first bridge's speed is at stake
            self.log.warning(f"the override bridge's warm-up failed: {exc!r}")

    def _hold_tools(self):
        """(PenIk of the holds' own - pinocchio data apart from the streamer's stops -, RobotModel,
        RobotConfig), made once (at a job's start: the first hold does not wait for it)."""
        if self._hold_ik is None:
            from nurbs_interp_ros.robot.ik import PenIk

            from .stream_hold import SetupEstimate
            _, robot, cfg = self.tools()
            self._hold_ik, self._hold_setup = PenIk(robot, cfg.ik), SetupEstimate()
            self._bridge_setup = {False: SetupEstimate(), True: SetupEstimate()}   # lower, higher
        return (self._hold_ik, *self.tools()[1:])

    def _apply(self, job, feed, k: int, scale: float, kind: str, t_msg: float) -> bool:
        if feed is None:
            self.status(job, "override_refused", reason=f"{kind}: the running job is planned whole "
                        "(stream.windowed_above_s): it cannot be re-timed", requested=scale)
            return False
        # in the approach: at its first setpoint; later as soon as re-timings of this kind come
        i = feed.retime(max(k + feed.lead(scale, self.reaction), feed.start), scale)
        if i is None:
            self.status(job, "override_refused", reason=f"{kind}: no setpoint ahead of the stream to "
                        "re-time after (the job is ending or stopping)", requested=scale)
            return False
        with self._lock:
            self.pending[feed.asked_gen] = {"kind": kind, "requested": scale, "index": i, "t_msg": t_msg}
            self._announce.add(feed.asked_gen)
        return True

    # -- the streamer and the planning process ---------------------------------------------------------
    def streamed(self, job: str, feed, i: int, feed_row, late_ns: int | None = None) -> None:
        """The streamer published curve setpoint i (``late_ns`` after its deadline): a re-timing's
        first one ends its reaction; the first held setpoint is reported ('held', u and s [m])."""
        if self.pending:                       # the first setpoint of a re-timing asked for
            with feed._cv:                     # (the feed's thread adds to both meanwhile)
                spliced, timings = dict(feed.spliced), list(feed.retime_timings)
            with self._lock:
                for gen in [g for g in self.pending if i in _starts(spliced, g)]:
                    r = self.pending.pop(gen)
                    r["reaction_ms"] = round((time.perf_counter() - r.pop("t_msg")) * 1e3, 3)
                    if late_ns is not None:        # (of the reaction: the streamer behind its clock)
                        r["late_ms"] = round(late_ns * 1e-6, 3)
                    r["spliced_at"], r["tries"] = i - 1, max(spliced) - gen + 1
                    r["stages_ms"] = next(({k: round(v, 3) for k, v in t.items() if k != "gen"}
                                           for t in reversed(timings) if t["gen"] >= gen), None)
                    self.reactions.append(r)
        if (feed.held and i >= feed.held_index and not feed.announced and not self.hold
                and feed.streamed_gen == self._bridge_gen):
            self.hold = True                   # an override bridge's stop: its re-timing never came
            self.log.warning(f"job {job!r}: held at the end of the override's bridge (the planning "
                             "process did not re-time it in time); feed_hold false resumes")
            now = time.monotonic()
            asks = [{"gen": g, "index": k, "ahead": a, "ms_ago": round((now - t) * 1e3, 1)}
                    for g, k, a, t in list(feed.asks) if g > self._bridge_gen]
            self.status(job, "holding", override=self.override, by="bridge", asks=asks,
                        reason="the re-timing of the override did not come before the end of the node's bridge")
        if self.hold and feed.held and i >= feed.held_index and not feed.announced:
            feed.announced = True
            self.status(job, "held", u=float(feed_row[0]), s=float(feed_row[1]))

    def on_planning_event(self, job: str, kind: str, info: dict) -> None:
        """From the planning process: "retimed", "retime_refused", "capped"."""
        if kind == "retimed":
            if info.get("gen") not in self._announce:
                return                                 # asked again (too late): announced already
            self._announce.discard(info.get("gen"))
            self.status(job, "override", override=info.get("feed_scale"), requested=info.get("requested"),
                        index=info.get("index"), u=info.get("u"), plan_s=info.get("plan_s"))
        elif kind == "capped":
            self.override = min(self.override, float(info.get("feed_scale", self.override)))
            feed, index, gen = self.running()[1], info.get("index"), info.get("gen")
            if feed is not None and index is not None:         # as the stream numbers it
                index = None if gen in feed.prepared_gens and gen not in feed.spliced else (
                    index + feed.offsets.get(gen, 0))          # (a prepared resume: not streamed yet)
            self.status(job, "override_capped", override=info.get("feed_scale"), index=index,
                        reason=info.get("reason"))
        else:
            if info.get("traceback"):                  # a bug of the re-timing, not a refusal's reason
                self.log.error(f"job {job!r}: re-timing failed, the plan goes on:\n{info['traceback']}")
            feed = self.running()[1]
            if feed is not None and info.get("gen") in feed.prepared_gens and info.get("gen") not in self.pending:
                self.log.info(f"job {job!r}: the resume prepared while held was refused ({info.get('reason')}); "
                              "it is planned when asked for")
                return                                 # (nobody asked for it yet: no status)
            reason = info.get("reason")
            if feed is not None and self._bridge_gen is not None and feed.streamed_gen == self._bridge_gen:
                reason = f"{reason} (the node's bridge at the new override holds the job at its end)"
            self.status(job, "override_refused", reason=reason, index=info.get("index"))

    def job_started(self, job: str, stream_job, feed, curve_start: int) -> None:
        """A job starts streaming (a hold is per job; the override carries over): a windowed job
        planned at another override is re-timed at its first curve setpoint."""
        with self._lock:
            self.pending.clear()
            self._announce.clear()
            self.reactions = []
        self.hold, self.approach_hold, self.curve_start = False, None, int(curve_start)
        self._bridge_gen = None                    # (an earlier job's bridge ends with its feed)
        if stream_job is None:
            return
        stream_job.listener = lambda kind, info: self.on_planning_event(job, kind, info)
        if self.tools is not None:
            self._hold_tools()
            if feed is not None:               # (on a thread: the stream starts meanwhile)
                from .stream_bridge import warm_up
                threading.Thread(target=self._warm, args=(warm_up, feed), name="bridge_warm_up",
                                 daemon=True).start()
        if self.override != stream_job.feed_scale:
            self._apply(job, feed, feed.start - self.reaction, self.override, "override", time.perf_counter())

    def in_approach(self, job: str, seq, k: int, last, approach_qdd, q_first, node):
        """The approach's setpoint source: ``seq``, or once a hold came in the approach an
        ros.setpoints.ApproachHold (a joint-space stop, rest, a new approach on resume); 'held'
        is reported at the first setpoint at rest."""
        from .setpoints import ApproachHold, make_stop
        if self.approach_hold and not isinstance(seq, ApproachHold) and k > 0:
            stop = make_stop(None, None, True, 0, k, last, approach_qdd, (node.app_v, node.app_a, node.app_j), node)
            seq = ApproachHold(stop, stop.g.p[-1] if stop.n else last[1], q_first,
                               (node.app_v, node.app_a, node.app_j), node.robot, lambda: not self.hold)
        if isinstance(seq, ApproachHold) and k == seq.rest_index and self.hold:
            self.status(job, "held", u=0.0, s=0.0, approach=True, q=seq.q_rest.tolist())
        if isinstance(seq, ApproachHold) and seq.end is not None:
            self.approach_hold = False                 # resumed: holds on the curve from now
        return seq

    def job_ended(self) -> list[dict]:
        with self._lock:
            self.pending.clear()
            out, self.reactions = self.reactions, []
        self.hold = False
        return out


def _starts(spliced: dict, gen: int) -> set:
    """The first curve setpoint of the generation asked for (or of its re-asked successors)."""
    later = [g for g in spliced if g >= gen]
    return {spliced[min(later)]} if later else set()


def _plain(x):
    """A requested value as the status can carry it (JSON has no NaN or infinity)."""
    try:
        f = float(x)
    except (TypeError, ValueError):
        return repr(x)
    return f if math.isfinite(f) else repr(f)
