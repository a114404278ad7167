"""Node-level time from sending a curve document to 'started' (the first setpoint follows at
once), planner_node and sim_node as processes on loopback DDS; each job is cancelled right
after it started (a path stop). Arguments: numbers of chained butterflies (1 = the butterfly,
planned whole; 2 = 10 s, 37 = 3 min, 371 = 30 min of motion, planned as they stream).

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST CYCLONEDDS_URI=file://$PWD/config/cyclonedds-loopback.xml \
        .venv/bin/python test/measure_first_setpoint.py 1 2 37 371
"""
import json, subprocess, sys, time
from pathlib import Path
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))
import test_nodes_e2e as E
from nurbs_interp_ros.ros.transport import rclpy_api
from nurbs_interp_ros.ros.transport.discovery import loopback_env
from nurbs_interp_ros.ros.transport.testing import test_domain_id
from conftest import butterfly_chain
dom = test_domain_id(); env = loopback_env(dom); procs = []; col = None
try:
    for mod, cfg in (("sim_node", "sim.yaml"), ("planner_node", "planner.yaml")):
        procs.append(subprocess.Popen([sys.executable, "-m", f"nurbs_interp_ros.ros.{mod}", "--ros-args", "--params-file",
                                       str(ROOT / "config" / cfg), "-r", f"__ns:={E.NAMESPACE}",
                                       *(["-p", f"jitter_buffer:={E.JITTER_BUFFER}"] if mod == "sim_node" else [])],
                                      env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, text=True))
    col = E.Collector(rclpy_api("embedded"), dom)
    end = time.time() + 60
    while time.time() < end and not (col.pub_curve.get_subscription_count() and col.drive):
        time.sleep(0.1)
    time.sleep(3.0)          # the planner's planning process starts after its subscriptions (warm_up)
    for n in [int(a) for a in sys.argv[1:]]:
        doc = butterfly_chain(n); doc["id"] = f"chain{n}"
        text = json.dumps(doc)
        s0, k0, f0 = col.mark()
        t0 = time.time()
        col.send(col.pub_curve, text)
        st = col.wait_status(doc["id"], ("started",), s0, 600)
        t_started = time.time() - t0
        col.send(col.pub_cancel, doc["id"])
        fin = col.wait_status(doc["id"], E.TERMINAL, s0, 600)
        acc = next((s for s in col.status[s0:] if s.get("job") == doc["id"] and s["state"] == "accepted"), {})
        print(f"butterflies {n}: latency {st.get('latency')}; server first chunk {acc.get('first_chunk_s')} s ({acc.get('first_chunk_cpu_s')} CPU); doc {len(text)/1e6:.2f} MB, send -> started {t_started:.3f} s, "
              f"approach {st.get('approach_setpoints')} setpoints, windowed {st.get('windowed')}, terminal {fin['state']} ({fin.get('reason')})", flush=True)
finally:
    if col: col.close()
    for p in procs: p.terminate()
    for p in procs: p.wait(timeout=10)
