"""A job's footprint for ``nurbs_bench`` (section 7): whole-job against windowed planning.

For chained butterflies of ~5 s, ~3 min and ~30 min of motion at the butterfly's limits (the
butterfly's curvature-grid density per copy, ``core.long_curves``), each pipeline runs in a child
process of its own, core planning alone and with the IK and the plan check of the setpoints
(whole-job: ``solve_path`` + ``check_plan`` of every setpoint, as the node did before windowed
jobs; windowed: ``robot.stream_job.start_stream_job`` as the node's planning process runs it -
chunks of 100, each handed on once the check covers its path stop plus the margin - and core
alone with the same chunking), the robot model built and a first plan done before the document
arrives (as the node has them), so its peak resident memory (VmHWM) is its own: the time from the curve
document's arrival (its JSON text; parsing included) to the first sample, the whole planning
time (wall and CPU: the machine may be shared), and the peak RSS, absolute and above the child's
state before the document arrived (``curve_mb``: what of it is the input curve itself, which
the windowed planner holds whole).
The traversal time ratio (windowed / whole-job) is the number of samples of each, i.e. the
durations on the 1 kHz grid.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["JOBS", "run_child", "BUTTERFLY"]

# (name, seconds of motion) of the long jobs; --quick runs the first two (the IK stage on the first)
JOBS = (("5 s", 5.0), ("3 min", 180.0), ("30 min", 1800.0))
BUTTERFLY = Path(__file__).resolve().parents[1] / "data" / "butterfly.json"
CHILD_TIMEOUT_S = 1800


def _vm_hwm_mb() -> float:
    """Peak resident set size of this process so far [MB] (Linux /proc; ru_maxrss elsewhere)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _robot():
    from .config import load_robot_config
    from .ik import PenIk
    from .model import RobotModel, pen_down_rotation
    cfg = load_robot_config()
    robot = RobotModel(cfg.model)
    return cfg, robot, PenIk(robot, cfg.ik), pen_down_rotation(cfg.placement)


def _whole(doc, cfg, model):
    from ..core.plan import plan_curve
    plan = plan_curve(doc, cfg)
    if model is not None:                          # IK and the check of every setpoint
        from .curve import to_base
        from .ik import check_plan
        rcfg, robot, ik, rot = model
        targets = to_base(plan.samples.points, doc.length_scale_to_m, rcfg.placement)
        check_plan(ik.solve_path(targets, rot, plan.samples.t), robot, rcfg.limits, doc.limits.period)
    return plan


def _warm_up(cfg, model) -> None:
    """What the node's planning process does before its first job (ros.stream_server._warm_plan):
    the packaged butterfly planned to its first chunk (with the IK and checks when ``model``), so
    neither pipeline's figures include the first plan's one-time costs."""
    from ..config import read_document
    from ..core.lookahead_window import STREAM_CHUNK as CHUNK, STREAM_FIRST_CHUNK as FIRST_CHUNK
    from ..core.lookahead import LookaheadConfig, plan_lookahead
    doc = read_document(json.loads(BUTTERFLY.read_text()))
    next(iter(plan_lookahead(doc, cfg, LookaheadConfig(chunk_samples=CHUNK, first_chunk_samples=FIRST_CHUNK,
                                                        keep_records=False))))
    if model is not None:
        from .stream_job import start_stream_job
        rcfg, robot, ik, _ = model
        start_stream_job(doc, cfg, rcfg, period=doc.limits.period, robot=robot, ik=ik)


def _child(copies: int, pipeline: str) -> dict:
    """Plan one job in this process; returns the figures (printed as JSON by main)."""
    from ..config import read_document
    from ..core.long_curves import butterfly_chain, curvature_samples_for
    from ..core.lookahead_window import STREAM_CHUNK as CHUNK, STREAM_FIRST_CHUNK as FIRST_CHUNK
    from ..core.lookahead import LookaheadConfig, plan_lookahead
    from ..core.plan import PlannerConfig
    text = json.dumps(butterfly_chain(json.loads(BUTTERFLY.read_text()), copies))
    cfg = PlannerConfig(curvature_samples=curvature_samples_for(copies))
    with_ik = pipeline.endswith("+ik")
    model = _robot() if with_ik else None          # the node has its robot model before a job arrives
    _warm_up(cfg, model)
    base = _vm_hwm_mb()
    t0, c0 = time.perf_counter(), time.process_time()
    doc = read_document(text)
    if pipeline.startswith("whole"):
        plan = _whole(doc, cfg, model)
        first = time.perf_counter() - t0          # the first sample exists once the plan does
        first_cpu = time.process_time() - c0
        n, duration, figures = int(plan.samples.t.size), plan.duration, plan.figures
        lookahead = input_mb = float("nan")
    else:
        first, first_cpu, n = None, None, 0
        if with_ik:                                # as the node's planning process runs a job
            from .stream_job import start_stream_job
            rcfg, robot, ik, _ = model
            job = start_stream_job(doc, cfg, rcfg, period=doc.limits.period, robot=robot, ik=ik)
            first, first_cpu = time.perf_counter() - t0, time.process_time() - c0
            planner, source = job.planner, job.chunks()
        else:
            planner = plan_lookahead(doc, cfg, LookaheadConfig(chunk_samples=CHUNK, first_chunk_samples=FIRST_CHUNK,
                                                               keep_records=False))
            source = planner
        for chunk in source:                       # streamed and dropped, as a node would
            if first is None:
                first, first_cpu = time.perf_counter() - t0, time.process_time() - c0
            n += len(chunk)
        duration, figures = planner.duration, planner.figures
        lookahead = planner.stats.max_lookahead_length / doc.limits.feedrate
        curve = planner.curve                      # the input, held whole: the document's curve
        input_mb = sum(a.nbytes for a in (curve.control_points, curve.weights, curve.knots, curve._coeffs,
                                          *curve._horner)) / 2 ** 20
    total, total_cpu = time.perf_counter() - t0, time.process_time() - c0
    peak = _vm_hwm_mb()
    return {"first_sample_s": first, "first_sample_cpu_s": first_cpu, "plan_s": total, "plan_cpu_s": total_cpu,
            "duration_s": duration, "samples": n,
            "peak_rss_mb": peak, "rss_growth_mb": peak - base, "limits_held": not figures.violations,
            "feed_fluctuation_max": figures.feed_fluctuation_max, "lookahead_s_at_feedrate": lookahead,
            "curve_mb": input_mb}


def run_child(copies: int, pipeline: str) -> dict:
    """One job ("whole", "windowed", "whole+ik" or "windowed+ik") in a child process: its figures."""
    proc = subprocess.run([sys.executable, "-m", "nurbs_interp_ros.robot.job_footprint", "--child", str(copies), pipeline],
                          capture_output=True, text=True, timeout=CHILD_TIMEOUT_S)
    if proc.returncode != 0:
        raise RuntimeError(f"job_footprint child ({copies} copies, {pipeline}) failed ({proc.returncode}): "
                           f"{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--child", nargs=2, metavar=("COPIES", "PIPELINE"), required=True)
    args = ap.parse_args(argv)
    print(json.dumps(_child(int(args.child[0]), args.child[1])))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
