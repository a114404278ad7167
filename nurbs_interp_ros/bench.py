"""``nurbs_bench``: benchmarks that print figures (they assert nothing about timing).

Every figure is measured in one run on one machine, beside a peer or a bound where one exists:
1. NURBS evaluation (C, C', C'') throughput against geomdl and scipy's BSpline (homogeneous).
2. S-curve planning time per profile against Ruckig on the same random cases; duration difference.
3. Traversal time against the acceleration-limited time-optimal bound (v <= v^R(s), |a_t| <= A_t).
4. Interpolation precision and cost per step, ``paper`` against ``corrected``, with the published
   figures beside them.
5. Planning time / motion duration (goal <= 0.01), IK time per setpoint, MuJoCo real-time factor.
6. The 1 kHz stream over the transport in a real-time butterfly run, beside an empty loop.
7. Long toolpaths: time to the first sample and peak memory against the job's duration, whole-job
   against windowed planning (``robot.job_footprint``, one child process per pipeline).
8. Re-timing cost (``bench_retime``): time from a state to the first chunk, time per sample
   against the normal plan.
"""
from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np


def _butterfly():
    from .config import load_document
    return load_document(Path(__file__).resolve().parent / "data" / "butterfly.json")


PUBLISHED = {
    "fang2022_u_end": 0.999993, "fang2022_end_speed_mm_s": 0.00042,
    "fang2022_u_end_simpson_only": 0.998752, "fang2022_end_speed_simpson_only_mm_s": 0.0043165,
    "erwinski2022_step_arc_error_mse_range": [1.6e-20, 1.3e-7], "erwinski2022_us_per_step": [3.0, 4.3],
}


def _curves():
    """The butterfly and three other curves (document dicts, mm)."""
    from .config import read_document
    b = _butterfly()
    r = np.sqrt(0.5)
    circle = {"id": "circle r=20", "units": "mm", "degree": 2,
              "control_points": [[20, 0], [20, 20], [0, 20], [-20, 20], [-20, 0], [-20, -20], [0, -20],
                                 [20, -20], [20, 0]],
              "weights": [1, r, 1, r, 1, r, 1, r, 1],
              "knots": [0, 0, 0, .25, .25, .5, .5, .75, .75, 1, 1, 1]}
    th = np.linspace(0, 6 * np.pi, 40)
    helix = {"id": "helix 3D", "units": "mm", "degree": 3,
             "control_points": np.column_stack([30 * np.cos(th), 30 * np.sin(th), 2 * th]).tolist()}
    rng = np.random.default_rng(7)
    wiggle = {"id": "random quintic", "units": "mm", "degree": 5,
              "control_points": np.cumsum(rng.normal(size=(30, 2)) * 8, axis=0).tolist(),
              "weights": rng.uniform(0.5, 2.0, 30).tolist()}
    return [b] + [read_document(d) for d in (circle, helix, wiggle)]


def _timeit(fn, repeats):
    best = np.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench_evaluation(quick: bool) -> list[dict]:
    from geomdl import NURBS
    from scipy.interpolate import BSpline
    from .core.plan import curve_from_document
    doc = _butterfly()
    curve = curve_from_document(doc)
    n = 100_000
    u = np.linspace(0.0, 1.0, n)
    t_ours, ours = _timeit(lambda: curve.derivatives(u, 2), 3)
    homog = np.hstack([doc.control_points * doc.weights[:, None], doc.weights[:, None]])
    spl = BSpline(doc.knots, homog, doc.degree)
    d1, d2 = spl.derivative(1), spl.derivative(2)

    def scipy_eval():
        A, A1, A2 = spl(u), d1(u), d2(u)
        w, w1, w2 = A[:, -1:], A1[:, -1:], A2[:, -1:]
        c = A[:, :-1] / w
        c1 = (A1[:, :-1] - c * w1) / w
        c2 = (A2[:, :-1] - 2 * c1 * w1 - c * w2) / w
        return np.stack([c, c1, c2])
    t_scipy, sc = _timeit(scipy_eval, 3)
    g = NURBS.Curve()
    g.degree = doc.degree
    g.ctrlpts = [list(p) + [0.0] for p in doc.control_points]
    g.weights = list(doc.weights)
    g.knotvector = list(doc.knots)
    m = 1000 if quick else 10_000
    ug = u[:: n // m][:m]
    t0 = time.perf_counter()
    gd = np.array([g.derivatives(float(x), order=2) for x in ug])[:, :, :2]
    t_geomdl = (time.perf_counter() - t0) * n / m
    diff_g = float(np.max(np.abs(gd.transpose(1, 0, 2) - ours[:, :: n // m][:, :m])))
    diff_s = float(np.max(np.abs(sc - ours)))
    return [{"method": "ours (per-span Taylor/Horner)", "points_per_s": n / t_ours, "ratio_vs_ours": 1.0,
             "max_abs_diff_vs_ours": 0.0},
            {"method": "scipy BSpline (homogeneous)", "points_per_s": n / t_scipy,
             "ratio_vs_ours": t_scipy / t_ours, "max_abs_diff_vs_ours": diff_s},
            {"method": f"geomdl 5 (timed on {m}, scaled)", "points_per_s": n / t_geomdl,
             "ratio_vs_ours": t_geomdl / t_ours, "max_abs_diff_vs_ours": diff_g}]


def bench_scurve(quick: bool) -> list[dict]:
    import ruckig
    from .core.scurve import InfeasibleProfile, ProfileLimits, min_transition_distance, plan_profile
    rng = np.random.default_rng(11)
    n = 1000 if quick else 10_000
    cases = []
    while len(cases) < n:
        V, A, J = rng.uniform(10, 200), rng.uniform(100, 5000), rng.uniform(1e3, 1e5)
        vs, ve = rng.uniform(0, V) * (rng.random() > 0.2), rng.uniform(0, V) * (rng.random() > 0.2)
        smin = min_transition_distance(vs, ve, A, J)
        L = smin + rng.exponential(20.0) * (rng.random() > 0.05)
        cases.append((L, vs, ve, V, A, J))
    t0 = time.perf_counter()
    ours = []
    for L, vs, ve, V, A, J in cases:
        try:
            ours.append(plan_profile(L, vs, ve, ProfileLimits(V, A, J)).duration)
        except InfeasibleProfile:
            ours.append(np.nan)
    t_ours = time.perf_counter() - t0
    otg = ruckig.Ruckig(1)
    inp, traj = ruckig.InputParameter(1), ruckig.Trajectory(1)
    t0 = time.perf_counter()
    theirs = []
    for L, vs, ve, V, A, J in cases:
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [vs], [0.0]
        inp.target_position, inp.target_velocity, inp.target_acceleration = [L], [ve], [0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [V], [A], [J]
        inp.min_velocity = [0.0]
        res = otg.calculate(inp, traj)
        theirs.append(traj.duration if res in (ruckig.Result.Working, ruckig.Result.Finished) else np.nan)
    t_ruckig = time.perf_counter() - t0
    ours, theirs = np.array(ours), np.array(theirs)
    # L exactly at the minimum transition distance: Ruckig often fails or returns a slower profile
    # there, so those cases are reported apart (ours is the direct transition, the optimum).
    boundary = np.array([L <= min_transition_distance(vs, ve, A, J) * (1 + 1e-9) for L, vs, ve, V, A, J in cases])
    ok = np.isfinite(ours) & np.isfinite(theirs)
    inner = ok & ~boundary
    return [{"cases": n, "compared": int(inner.sum()), "ours_us_per_profile": t_ours / n * 1e6,
             "ruckig_us_per_profile": t_ruckig / n * 1e6, "ours_over_ruckig_time": t_ours / t_ruckig,
             "max_abs_duration_diff_s": float(np.max(np.abs(ours[inner] - theirs[inner]))),
             "boundary_cases": int(boundary.sum()),
             "boundary_ruckig_failed": int(np.sum(boundary & ~np.isfinite(theirs))),
             "boundary_ruckig_slower_by_max_s": float(np.nanmax(np.where(boundary & ok, theirs - ours, np.nan)))
             if np.any(boundary & ok) else 0.0}]


def acceleration_bound(plan, ds_target: float) -> tuple[float, float]:
    """Time-optimal traversal time with v <= v^R(s) (eq. 21 at every point) and |a_t| <= A_t.

    Forward/backward integration on a fine arc-length grid (v^2 changes by at most 2 A ds per
    cell); no jerk limit, so every jerk-limited plan takes at least this long. Returns
    (bound, jerk-limited approximation of the optimum).
    """
    from .core.arclength import ArcLengthTable
    from .core.segmentation import junction_speed_limit
    table = ArcLengthTable(plan.curve)
    n = max(int(table.total_length / ds_target), 1000)
    s = np.linspace(0.0, table.total_length, n + 1)
    u = table.u_of_s(s)
    vlim = junction_speed_limit(plan.curve.curvature(u), plan.limits)
    vlim[0] = vlim[-1] = 0.0
    A = plan.limits.max_tangential_acceleration
    ds = np.diff(s)
    v2 = vlim ** 2
    for i in range(n):
        v2[i + 1] = min(v2[i + 1], v2[i] + 2 * A * ds[i])
    for i in range(n - 1, -1, -1):
        v2[i] = min(v2[i], v2[i + 1] + 2 * A * ds[i])
    v = np.sqrt(np.maximum(v2, 0.0))
    t_bound = float(np.sum(2 * ds / np.maximum(v[:-1] + v[1:], 1e-300)))
    return t_bound, _jerk_approximation(s, v, plan.limits)


def _jerk_approximation(s: np.ndarray, v: np.ndarray, limits) -> float:
    """Jerk-limited estimate of the optimum (an approximation, not a bound): time-optimal S-curves
    between the speed minima of the acceleration-limited optimum (the points where a curve limit
    binds), each block's peak capped at that optimum's peak over the block, the minima's speeds
    scanned for jerk feasibility (eqs. 22-25). It keeps the acceleration optimum's binding
    points and adds what the jerk limit costs in between.
    """
    from .core.interpolation import profile_limits, schedule_blocks
    inner = np.flatnonzero((v[1:-1] < v[:-2]) & (v[1:-1] <= v[2:])) + 1
    idx = np.unique(np.concatenate([[0], inner, [len(v) - 1]]))
    caps = np.array([v[a:b + 1].max() for a, b in zip(idx[:-1], idx[1:])])
    return schedule_blocks(s[idx], v[idx], profile_limits(limits), caps).schedule.duration


def bench_traversal(quick: bool) -> list[dict]:
    from .core.plan import PlannerConfig, plan_curve
    rows = []
    for doc in _curves():
        plan = plan_curve(doc, PlannerConfig())
        bound, jerk_approx = acceleration_bound(plan, 0.01 if quick else 0.002)
        rows.append({"curve": doc.id, "length_mm": plan.total_length, "plan_s": plan.duration,
                     "accel_bound_s": bound, "plan_over_bound": plan.duration / bound,
                     "jerk_approx_s": jerk_approx, "plan_over_jerk_approx": plan.duration / jerk_approx,
                     "blocks": len(plan.blocks), "plan_time_s": plan.plan_time_s,
                     "plan_time_over_duration": plan.plan_time_s / plan.duration})
    return rows


def bench_interpolation() -> list[dict]:
    from .core.arclength import ArcLengthTable
    from .core.interpolation import corrected_parameters, taylor_parameters
    from .core.plan import PlannerConfig, plan_curve
    doc = _butterfly()
    rows = []
    for name, cfg in (("paper, no Algorithm 1", PlannerConfig(method="paper", algorithm1=False)),
                      ("paper + Algorithm 1", PlannerConfig(method="paper")),
                      ("corrected", PlannerConfig())):
        plan = plan_curve(doc, cfg)
        smp = plan.samples
        table = ArcLengthTable(plan.curve)
        uc = np.clip(smp.u, 0.0, 1.0)
        err = table.length_between(uc[:-1], uc[1:]) - np.diff(smp.s)
        if cfg.method == "paper":
            t_step, _ = _timeit(lambda: taylor_parameters(plan.curve, smp.v, smp.a, plan.limits.period), 1)
        else:
            t_step, _ = _timeit(lambda: corrected_parameters(table, smp.s), 3)
        rows.append({"method": name, "step_arc_error_rms_mm": float(np.sqrt(np.mean(err ** 2))),
                     "step_arc_error_max_mm": float(np.max(np.abs(err))),
                     "step_arc_error_mse_mm2": float(np.mean(err ** 2)),
                     "arc_error_sum_mm": float(np.sum(err)),
                     "feed_fluctuation_max": plan.figures.feed_fluctuation_max,
                     "u_end": plan.u_end, "end_speed_mm_s": plan.end_speed,
                     "us_per_step": t_step / (smp.t.size - 1) * 1e6})
    return rows


def bench_robot(repeats: int) -> list[dict]:
    """IK time per setpoint (Pinocchio, warm-started) and MuJoCo lockstep real-time factor, from
    the plan -> joints stage (robot.job) at the drive's period."""
    from .config import planner_config
    from .robot.config import RobotConfig
    from .robot.curve import BaseFrameCurve, contour_errors
    from .robot.ik import PenIk
    from .robot.job import joint_job, plan_joint_job
    from .robot.model import RobotModel
    from .robot.sim import DriveSim, run_lockstep
    from .ros.realtime import PERIOD
    doc = _butterfly()
    cfg = RobotConfig()
    robot = RobotModel(cfg.model)
    ik = PenIk(robot, cfg.ik)
    jobs = [plan_joint_job(doc, planner_config(), cfg, period=PERIOD, robot=robot, ik=ik)]
    jobs += [joint_job(doc, jobs[0].samples, cfg, period=PERIOD, robot=robot, ik=ik)
             for _ in range(repeats - 1)]
    ik_s = min(j.checks["ik_time_per_setpoint_s"] for j in jobs)
    job = jobs[-1]
    n = len(job.t)
    rows = [{"what": f"IK {cfg.model.name} (warm-started Newton on SE(3) log)",
             "us_per_setpoint": ik_s * 1e6, "setpoints": n,
             "newton_iterations_mean": float(job.joints.iterations[1:].mean()),
             "residual_max_m": float(job.joints.position_error.max()),
             "plan_check_ms": min(j.checks["check_time_s"] for j in jobs) * 1e3,
             "real_time_factor": PERIOD / ik_s}]
    sim = DriveSim(cfg, robot=robot)
    wall, run = _timeit(lambda: run_lockstep(sim, job.q, job.t), repeats)
    ce = contour_errors(BaseFrameCurve.from_document(doc, cfg.placement), run.pen)
    rows.append({"what": "MuJoCo lockstep drive simulation", "us_per_setpoint": run.wall_time_s / n * 1e6,
                 "setpoints": n, "newton_iterations_mean": float("nan"),
                 "residual_max_m": float(ce.max()), "plan_check_ms": float("nan"),
                 "real_time_factor": n * sim.period / run.wall_time_s})
    return rows


def _bare_loop(periods: int, spin_s: float = 2e-4) -> dict:
    """Period error of an empty 1 kHz loop with the planner's sleep-then-spin wait, same machine."""
    from .ros.realtime import PERIOD_NS as per
    from .ros.realtime import percentiles, sleep_until
    t0 = time.perf_counter_ns() + per
    sent = np.empty(periods, np.int64)
    for k in range(periods):
        sleep_until(t0 + k * per, int(spin_s * 1e9))
        sent[k] = time.perf_counter_ns()
    return percentiles(np.abs(np.diff(sent) - per) * 1e-6)


def bench_stream(quick: bool) -> list[dict]:
    """A real-time butterfly run over the transport (nurbs_demo: two node processes on loopback),
    beside an empty 1 kHz loop with the same wait on the same machine."""
    import subprocess
    import sys
    import tempfile
    out = Path(tempfile.mkdtemp(prefix="nurbs_bench_stream-"))
    proc = subprocess.run([sys.executable, "-m", "nurbs_interp_ros.ros.tools", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        raise RuntimeError(f"nurbs_demo failed ({proc.returncode}): {proc.stdout[-2000:]} {proc.stderr[-2000:]}")
    demo = json.loads((out / "demo.json").read_text())
    fin, rep, cpu = demo["final_status"], demo["report"], demo["cpu"]
    pe, lat = fin["period_error_ms"], rep["receive_latency_ms"]
    bare = _bare_loop(2000 if quick else 10_000)
    return [{"what": "planner_node stream (nurbs_demo, butterfly, real time)",
             "period_err_p50_ms": pe["p50"], "period_err_p99_ms": pe["p99"], "period_err_max_ms": pe["max"],
             "latency_p50_ms": lat["p50"], "latency_p99_ms": lat["p99"],
             "lost": int(fin["setpoints"] - (fin.get("sim_received") or 0)),
             "held": fin.get("sim_held_cycles"), "cpu_planner": cpu.get("planner_node", {}).get("cpu_fraction"),
             "cpu_sim": cpu.get("sim_node", {}).get("cpu_fraction"),
             "contour_error_max_mm": fin.get("contour_error_max_mm")},
            {"what": "empty 1 kHz loop, same sleep+spin wait (peer: this machine's floor)",
             "period_err_p50_ms": bare["p50"], "period_err_p99_ms": bare["p99"], "period_err_max_ms": bare["max"],
             "latency_p50_ms": float("nan"), "latency_p99_ms": float("nan"), "lost": 0, "held": 0,
             "cpu_planner": float("nan"), "cpu_sim": float("nan"), "contour_error_max_mm": float("nan")}]


def bench_planning(repeats: int) -> list[dict]:
    from .core.plan import PlannerConfig, plan_curve
    doc = _butterfly()
    rows = []
    for name, cfg in (("corrected", PlannerConfig()),
                      ("paper (Algorithm 1)", PlannerConfig(method="paper")),
                      ("paper (no Algorithm 1)", PlannerConfig(method="paper", algorithm1=False))):
        times, plan = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            plan = plan_curve(doc, cfg)
            times.append(time.perf_counter() - t0)
        med = statistics.median(times)
        rows.append({"case": f"butterfly {name}", "plan_time_s": med, "duration_s": plan.duration,
                     "plan_over_duration": med / plan.duration, "goal": 0.01,
                     "u_end": plan.u_end, "end_speed": plan.end_speed,
                     "iterations": plan.iterations, "samples": int(plan.samples.t.size)})
    return rows


def bench_long_toolpaths(quick: bool) -> list[dict]:
    """One row per job and stage (core only; core + IK and the plan check): whole-job and windowed
    side by side, each pipeline in a child process of its own (robot.job_footprint)."""
    from .core.long_curves import copies_for_duration
    from .robot.job_footprint import JOBS, run_child
    rows = []
    for n, (name, seconds) in enumerate(JOBS[:2] if quick else JOBS):
        copies = copies_for_duration(seconds)
        stages = (("core", ""), ("core + IK + check", "+ik"))
        for stage, suffix in stages[:1] if quick and n > 0 else stages:     # --quick: IK on 5 s only
            whole, win = run_child(copies, "whole" + suffix), run_child(copies, "windowed" + suffix)
            rows.append({
                "job": f"butterfly x{copies} ({name})", "stage": stage, "duration_s": win["duration_s"],
                "first_whole_s": whole["first_sample_s"], "first_windowed_s": win["first_sample_s"],
                "first_whole_cpu_s": whole["first_sample_cpu_s"], "first_windowed_cpu_s": win["first_sample_cpu_s"],
                "total_whole_cpu_s": whole["plan_cpu_s"], "total_windowed_cpu_s": win["plan_cpu_s"],
                "rss_whole_mb": whole["peak_rss_mb"], "rss_windowed_mb": win["peak_rss_mb"],
                "rss_growth_whole_mb": whole["rss_growth_mb"], "rss_growth_windowed_mb": win["rss_growth_mb"],
                "traversal_ratio": win["samples"] / whole["samples"],
                "lookahead_s": win["lookahead_s_at_feedrate"], "curve_mb": win["curve_mb"],
                "fluct_whole": whole["feed_fluctuation_max"], "fluct_windowed": win["feed_fluctuation_max"],
                "limits_held": bool(whole["limits_held"] and win["limits_held"])})
    return rows


def _bench_reaction(quick: bool) -> list[dict]:
    from .bench_reaction import bench_reaction
    return bench_reaction(quick)


def _bench_retime(quick: bool) -> list[dict]:
    from .bench_retime import bench_retime
    return bench_retime(quick)


def _print_table(title: str, rows: list[dict]) -> None:
    print(f"\n## {title}")
    if not rows:
        return
    keys = list(rows[0])
    print(" | ".join(keys))
    for r in rows:
        print(" | ".join(f"{r[k]:.6g}" if isinstance(r[k], float) else str(r[k]) for k in keys))


def bench_main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="nurbs_bench", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer repeats (CI smoke run, < 1 min)")
    ap.add_argument("--out", default=None, help="also write the tables as DIR/bench.json")
    ap.add_argument("--section", action="append", default=None, metavar="KEY",
                    help="run only this section (repeatable): evaluation, scurve, traversal, interpolation, "
                         "planning, robot, stream, lookahead, retime, reaction")
    args = ap.parse_args(argv)
    machine = {"python": platform.python_version(), "machine": platform.machine(),
               "processor": platform.processor() or platform.machine(),
               "cpus": __import__("os").cpu_count()}
    print(f"nurbs_bench on {machine}")
    result = {"machine": machine}
    sections = (
        ("evaluation", "1. NURBS C, C', C'' at 100,000 u on the butterfly", lambda: bench_evaluation(args.quick)),
        ("scurve", "2. S-curve planning against Ruckig (same random cases, v_min = 0)", lambda: bench_scurve(args.quick)),
        ("traversal", "3. Traversal time against the acceleration-limited time-optimal bound",
         lambda: bench_traversal(args.quick)),
        ("interpolation", "4. Interpolation precision per 1 ms step (published: Fang 2022 u_end 0.999993, "
         "end speed 0.00042 mm/s; Erwinski 2022 MSE 1.6e-20..1.3e-7, 3-4.3 us/step)", bench_interpolation),
        ("planning", "5. Planning time / motion duration (goal <= 0.01)", lambda: bench_planning(1 if args.quick else 5)),
        ("robot", "5b. IK per setpoint and MuJoCo lockstep real-time factor (residual column: IK residual "
         "[m] / sim contour error max [m])", lambda: bench_robot(1 if args.quick else 3)),
        ("stream", "6. The 1 kHz stream over the transport (goal p99 period error <= 0.2 ms, 0 lost, 0 held); "
         "latency = planner stamp to sim receipt; CPU as a fraction of one core", lambda: bench_stream(args.quick)),
        ("lookahead", "7. Long toolpaths, whole-job vs windowed planning: time to the first sample (goal <= 0.5 s), "
         "peak RSS [MB], traversal time ratio (goal 1.000 within 1e-3); lookahead_s = look-ahead / feedrate",
         lambda: bench_long_toolpaths(args.quick)),
        ("retime", "8. Re-timing a running motion (feed override / hold / resume): time to the first chunk of 20 "
         "from a state with the job's piece cache and without (20 ms reaction budget with the IK), time per "
         "sample, beside the normal plan",
         lambda: _bench_retime(args.quick)),
        ("reaction", "9. Feed override / hold reaching the setpoint stream (the planning process + ChunkFeed read "
         "at 1 kHz, no DDS): request -> reply, first re-timed row, first re-timed setpoint read (goal <= 20 ms)",
         lambda: _bench_reaction(args.quick)),
    )
    unknown = set(args.section or ()) - {key for key, _, _ in sections}
    if unknown:
        ap.error(f"--section: unknown {sorted(unknown)}; known: {[key for key, _, _ in sections]}")
    for key, title, fn in sections:
        if args.section and key not in args.section:
            continue
        result[key] = fn()
        _print_table(title, result[key])
    result["published"] = PUBLISHED
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "bench.json").write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(bench_main())
