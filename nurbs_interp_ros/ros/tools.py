"""Command-line tools around the two nodes (``nurbs_report`` is ros/report.py).

* ``nurbs_publish CURVE.json [--topic nurbs_curve]``: publish a curve document once.
* ``nurbs_demo [--out DIR]``: sim_node + planner_node as processes, record, draw the butterfly,
  report, print a summary; exit 0 only if the job is done.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from .feedback import json_callback
from .realtime import PERIOD
from .report import TERMINAL, make_report

OUTPUT_TOPICS = {                      # everything the two nodes publish, plus the curve input
    "joint_setpoints": "sensor_msgs/msg/JointState",
    "tool_setpoint": "geometry_msgs/msg/PoseStamped",
    "feed": "std_msgs/msg/Float64MultiArray",
    "planner_status": "std_msgs/msg/String",
    "joint_states": "sensor_msgs/msg/JointState",
    "tool_pose": "geometry_msgs/msg/PoseStamped",
    "drive_status": "std_msgs/msg/String",
    "nurbs_curve": "std_msgs/msg/String",
}
BUTTERFLY = Path(__file__).resolve().parents[1] / "data" / "butterfly.json"


def _ros_args(argv):
    from .transport.params import remove_ros_args
    full = ["prog", *(sys.argv[1:] if argv is None else argv)]
    return full, remove_ros_args(full)[1:]


# ------------------------------------------------------------------------------ nurbs_publish
def publish_main(argv=None) -> int:
    """``nurbs_publish CURVE.json [--topic nurbs_curve] [--timeout S]``."""
    full, rest = _ros_args(argv)
    ap = argparse.ArgumentParser(prog="nurbs_publish", description="Publish a curve document "
                                 "(std_msgs/String JSON) once, after a subscriber matched.")
    ap.add_argument("curve", help="curve document (JSON)")
    ap.add_argument("--topic", default="nurbs_curve")
    ap.add_argument("--timeout", type=float, default=10.0,
                    help="seconds to wait for a subscriber (default 10)")
    ap.add_argument("--no-validate", action="store_true", help="send without parsing it first")
    args = ap.parse_args(rest)
    try:
        text = Path(args.curve).read_text(encoding="utf-8")
        if not args.no_validate:
            from nurbs_interp_ros.config import read_document
            read_document(text)
    except (OSError, ValueError) as exc:
        print(f"nurbs_publish: {args.curve}: {exc}", file=sys.stderr)
        return 2
    from .transport import rclpy_api
    ros = rclpy_api()
    rclpy = ros.rclpy
    rclpy.init(args=full)
    node = rclpy.node.Node("nurbs_publish")
    try:
        pub = node.create_publisher(ros.std_msgs.msg.String, args.topic, 10)
        end = time.monotonic() + args.timeout
        while pub.get_subscription_count() == 0:
            if time.monotonic() > end:
                print(f"nurbs_publish: no subscriber on {pub.topic_name} within "
                      f"{args.timeout:g} s", file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        # our writer sees the reader; let the reader see our writer too (volatile QoS: a
        # sample sent before the reader has matched its writer is never delivered to it)
        grace = time.monotonic() + MATCH_GRACE_S
        while time.monotonic() < grace:
            rclpy.spin_once(node, timeout_sec=0.05)
        msg = ros.std_msgs.msg.String()
        msg.data = text
        pub.publish(msg)
        if hasattr(pub, "wait_for_all_acked"):
            pub.wait_for_all_acked(timeout_sec=2.0) if ros.embedded else pub.wait_for_all_acked(
                ros.rclpy.duration.Duration(seconds=2.0))
        print(f"nurbs_publish: sent {args.curve} on {pub.topic_name}")
        return 0
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


# ------------------------------------------------------------------------------ nurbs_demo
def _config(name: str) -> str:
    from nurbs_interp_ros.config import config_path
    return str(config_path(name))


def node_commands(jitter_buffer: float | None = None) -> dict[str, list[str]]:
    """nurbs_demo's node processes: their params files, sim_node's with config/demo.yaml after
    config/sim.yaml (its jitter buffer), ``jitter_buffer`` [s] (if given) over both."""
    sim = ["--params-file", _config("sim.yaml"), "--params-file", _config("demo.yaml")]
    if jitter_buffer is not None:
        sim += ["-p", f"jitter_buffer:={jitter_buffer}"]
    return {mod: [sys.executable, "-m", f"nurbs_interp_ros.ros.{mod}", "--ros-args", *extra]
            for mod, extra in (("sim_node", sim),
                               ("planner_node", ["--params-file", _config("planner.yaml")]))}


def _stop_children(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


# After a subscriber matched, wait this long before the first publish (discovery is asymmetric).
MATCH_GRACE_S = 0.5


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a live process [s] (/proc/PID/stat fields 14 and 15)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def demo_main(argv=None) -> int:
    """``nurbs_demo [--out DIR] [--curve CURVE.json] [--jitter-buffer S]``."""
    ap = argparse.ArgumentParser(prog="nurbs_demo", description=demo_main.__doc__)
    ap.add_argument("--out", default="out/demo")
    ap.add_argument("--curve", default=str(BUTTERFLY))
    ap.add_argument("--jitter-buffer", type=float, default=None,
                    help="sim_node jitter buffer [s] (default: config/demo.yaml's, given after "
                         "config/sim.yaml)")
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--max-contour-error", type=float, default=0.05,
                    help="success needs the drawn curve within this [mm] (the robot's bar)")
    args = ap.parse_args(argv)
    from .environment import demo_environment
    from .transport import rclpy_api
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    if bag.exists():
        import shutil
        shutil.rmtree(bag)
    text = Path(args.curve).read_text(encoding="utf-8")
    from nurbs_interp_ros.config import read_document
    job = read_document(text).id or "job-1"
    try:
        env, domain = demo_environment(os.environ)       # the user's DDS settings where set
    except ValueError as exc:
        ap.error(str(exc))
    print(f"nurbs_demo: watch with ROS_DOMAIN_ID={domain} ros2 topic echo /joint_setpoints", flush=True)
    procs: list[subprocess.Popen] = []
    started: list[float] = []
    cpu: dict[str, dict] = {}
    ros = rclpy_api()
    rclpy = ros.rclpy
    node = recorder = None
    final = spin_thread = None
    spin_stop = threading.Event()
    try:
        for mod, argv in node_commands(args.jitter_buffer).items():
            log = open(out / f"{mod}.log", "w", encoding="utf-8")
            started.append(time.monotonic())
            procs.append(subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT))
        rclpy.init(args=[])                     # ROS_DOMAIN_ID and discovery range from os.environ
        node = rclpy.node.Node("nurbs_demo")
        from .record import Recorder
        recorder = Recorder(node, OUTPUT_TOPICS, bag, ros=ros).start()
        statuses: list[dict] = []
        drive: dict = {}
        log = node.get_logger()
        node.create_subscription(ros.std_msgs.msg.String, "planner_status",
                                 json_callback(statuses.append, log), 100)
        node.create_subscription(ros.std_msgs.msg.String, "drive_status",
                                 json_callback(drive.update, log), 10)
        pub = node.create_publisher(ros.std_msgs.msg.String, "nurbs_curve", 10)
        spin_thread = threading.Thread(target=spin_until, args=(rclpy, node, spin_stop),
                                       daemon=True)
        spin_thread.start()
        end = time.monotonic() + 60.0
        while not (pub.get_subscription_count() >= 2 and drive):   # planner + recorder
            if time.monotonic() > end or any(p.poll() is not None for p in procs) \
                    or not spin_thread.is_alive():
                print("nurbs_demo: nodes did not come up (see logs in "
                      f"{out})", file=sys.stderr)
                return 1
            time.sleep(0.05)
        time.sleep(0.5)                        # let the recorder match every output topic
        msg = ros.std_msgs.msg.String()
        msg.data = text
        pub.publish(msg)
        end = time.monotonic() + args.timeout
        while final is None:
            final = next((s for s in statuses if s.get("job") == job
                          and s.get("state") in TERMINAL), None)
            if final is None:
                if time.monotonic() > end or any(p.poll() is not None for p in procs) \
                        or not spin_thread.is_alive():
                    print("nurbs_demo: no terminal status", file=sys.stderr)
                    return 1
                time.sleep(0.05)
        time.sleep(0.5)
    except KeyboardInterrupt:
        return 130
    finally:
        if recorder is not None:
            counts = recorder.stop()
            (out / "bag_counts.json").write_text(json.dumps(counts, indent=1) + "\n")
        for name, p, t0 in zip(("sim_node", "planner_node"), procs, started):
            used = _cpu_seconds(p.pid)
            if used is not None:
                wall = time.monotonic() - t0
                cpu[name] = {"cpu_s": used, "wall_s": wall, "cpu_fraction": used / wall}
        _stop_children(procs)
        spin_stop.set()
        if spin_thread is not None:
            spin_thread.join(timeout=5.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    rep = make_report(bag, out / "report")
    d = rep.get("drive") or {}
    pe = final.get("period_error_ms") or {}
    print(f"nurbs_demo: {job}: {final['state']}"
          + (f" ({final.get('reason')})" if final.get("reason") else ""))
    if final["state"] in ("done", "cancelled"):
        print(f"  duration {(final['setpoints'] - final['approach_setpoints'] - 1) * PERIOD:.3f} s "
              f"(+ approach {final['approach_setpoints'] * PERIOD:.3f} s), u_end {final['u_end']:.9f}, "
              f"end speed {final['end_speed']:.3g} m/s")
        print(f"  contour error max {final['contour_error_max_mm']:.4f} mm, rms "
              f"{final['contour_error_rms_mm']:.4f} mm (report: {rep.get('contour_error_max_mm')})")
        print(f"  setpoints streamed {final['setpoints']}, received by sim "
              f"{final.get('sim_received')}, held cycles {final.get('sim_held_cycles')}, "
              f"skipped late {final.get('sim_skipped_late')}, sim clock behind "
              f"{final.get('sim_clock_behind_ms') or 0:.0f} ms")
        print(f"  planner period error p50 {pe.get('p50', 0):.3f} / p99 {pe.get('p99', 0):.3f} / "
              f"max {pe.get('max', 0):.3f} ms; recorded {rep['setpoints_recorded']} setpoints; "
              f"sim overruns {d.get('overruns')}")
    if cpu:
        print("  CPU " + ", ".join(f"{k} {v['cpu_fraction'] * 100:.0f}% of a core" for k, v in cpu.items())
              + " (whole process life, start-up included)")
    print(f"  bag {bag}, report {out / 'report'}")
    (out / "demo.json").write_text(json.dumps({"final_status": final, "report": rep, "cpu": cpu},
                                              indent=1, default=float) + "\n")
    # success = the curve was drawn: done, every setpoint reached the sim, and the drawing is
    # within the robot bar (a "done" with the sim playing nothing must not pass)
    problems = []
    if final["state"] != "done":
        problems.append(f"state {final['state']}")
    if final.get("sim_received") != final.get("setpoints"):
        problems.append(f"sim received {final.get('sim_received')} of {final.get('setpoints')} setpoints")
    ce = final.get("contour_error_max_mm")
    if not (isinstance(ce, (int, float)) and ce <= args.max_contour_error):
        problems.append(f"contour error max {ce} mm > {args.max_contour_error} mm")
    if problems:
        print("nurbs_demo: FAILED: " + "; ".join(problems), file=sys.stderr)
        return 1
    return 0


def spin_until(rclpy, node, stop: threading.Event) -> None:
    """Spin ``node`` until ``stop`` is set or the context shuts down (a callback's exception
    still ends the thread, loudly: threading's excepthook prints it)."""
    try:
        while not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.05)
    except rclpy.executors.ExternalShutdownException:
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(demo_main())
