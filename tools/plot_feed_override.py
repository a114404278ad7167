"""The README's feed override figure: the butterfly streamed through the robot pipeline (the
planning process and ChunkFeed, as planner_node runs it, read at 1 kHz without DDS) with override
steps 1.0 -> 0.5 -> 1.5, a feed hold (made as the node makes it: ros.stream_hold) and a resume;
v(t), a(t) from the streamed feed rows.

    .venv/bin/python tools/plot_feed_override.py docs/feed_override.png
"""
import sys
import time

import numpy as np


def main(out: str) -> int:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from nurbs_interp_ros.config import load_document, planner_config
    from nurbs_interp_ros.robot.config import load_robot_config
    from nurbs_interp_ros.robot.ik import PenIk
    from nurbs_interp_ros.robot.model import RobotModel
    from nurbs_interp_ros.ros.stream_feed import ChunkFeed
    from nurbs_interp_ros.ros.realtime import sleep_until
    from nurbs_interp_ros.ros.stream_hold import hold_in_node
    from nurbs_interp_ros.ros.stream_worker import RemoteStreamJob, shut_down_servers, warm_up
    from pathlib import Path
    cfg = load_robot_config()
    robot = RobotModel(cfg.model)
    warm_up(cfg)
    doc = load_document(Path(__file__).resolve().parents[1] / "nurbs_interp_ros" / "data" / "butterfly.json")
    job = RemoteStreamJob(doc, planner_config(), cfg, doc.limits.period)
    feed = ChunkFeed(job, start=0)
    changes = {700: 0.5, 1900: 1.5, 2900: 0.0}
    marks, rows, k, held_at = [], [], 0, None
    t_next = time.perf_counter()
    try:
        while k < len(feed):
            if k in changes:
                while not feed.available(k + 21):
                    time.sleep(0.001)
                if changes[k] == 0.0:            # the hold, as planner_node makes it
                    marks.append((hold_in_node(feed, PenIk(robot, cfg.ik), robot, cfg).index, "hold"))
                else:
                    feed.retime(k + 20, changes[k])
                    marks.append((k + 20, f"override {changes[k]:g}"))
            if feed.held and held_at is None and k >= feed.held_index:
                held_at = k
            if held_at is not None and k == held_at + 500:
                feed.retime(k + 20, 1.5)
                marks.append((k + 20, "resume (1.5)"))
                held_at = -1
            rows.append(feed.get(k)[3])
            t_next = max(t_next + 1e-3, time.perf_counter() - 0.05)
            sleep_until(int(t_next * 1e9), 200_000)   # read at 1 kHz, as the node's streamer
            k += 1
    finally:
        feed.close()
        shut_down_servers()
    f = np.array(rows)
    t = np.arange(len(f)) * doc.limits.period
    lim = doc.limits
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    ax1.plot(t, f[:, 2] * 1e3, lw=1.2, label="v (streamed feed rows)")
    for cap, style in ((1.0, ":"), (0.5, "--"), (1.5, "-.")):
        ax1.axhline(cap * lim.feedrate, color="grey", ls=style, lw=0.8)
    for i, text in marks:
        ax1.axvline(i * lim.period, color="tab:red", lw=0.6)
        ax1.annotate(text, (i * lim.period, 1.55 * lim.feedrate), fontsize=8, rotation=90, va="top", ha="right")
    ax1.set_ylabel("v [mm/s]")
    ax1.set_title("Butterfly with feed override 1.0 -> 0.5 -> 1.5, hold, resume at 1.5 (ends at u = 1, v = 0)")
    ax2.plot(t, f[:, 3] * 1e3, lw=1.0, color="tab:green")
    ax2.axhline(lim.max_tangential_acceleration, color="grey", ls=":", lw=0.8)
    ax2.axhline(-lim.max_tangential_acceleration, color="grey", ls=":", lw=0.8)
    ax2.set_ylabel("a_t [mm/s²]")
    ax2.set_xlabel("t [s] (curve setpoints, 1 kHz)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"{out}: {len(f)} setpoints, u_end {f[-1, 0]!r}, v_end {f[-1, 2]!r}, max v {f[:, 2].max() * 1e3:.2f} mm/s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "docs/feed_override.png"))
