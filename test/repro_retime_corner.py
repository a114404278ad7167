"""Reproduces a known problem (issue 14, session 10): core.retime.find_transition finds no
transition from a decelerating state just before the butterfly's tight corner at cap 150 mm/s.
It is a diagnostic script, not a test (pytest does not collect it). With HIGHER_PARTS =
(1.0, 0.5) no bridge fits there and every line says 'no bridge' or ends cleanly. With the
smaller parts (1.0, 0.5, 0.2, 0.05) most lines show the re-timing failure: the bridge's
cruise before the corner is short, and a late answer's ask again falls into its stop.

    .venv/bin/python test/repro_retime_corner.py 1805 1845 4           # as the code is
    .venv/bin/python test/repro_retime_corner.py 1805 1845 4 --parts   # with the smaller parts
"""
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))
from test_stream_bridge import bridge_at, read, read_until_spliced  # noqa: E402
from test_stream_override import CFG, job_feed, read_to_end  # noqa: E402

from nurbs_interp_ros.config import load_document  # noqa: E402
from nurbs_interp_ros.robot.model import RobotModel  # noqa: E402


def main(first: int, end: int, step: int) -> None:
    robot = RobotModel(CFG.model)
    doc = load_document(ROOT / "nurbs_interp_ros" / "data" / "butterfly.json")
    for at in range(first, end, step):
        try:
            with job_feed(robot, doc) as (job, feed):
                rows = []
                k, b0 = bridge_at(feed, rows, robot, 816, 0.5)
                k = read_until_spliced(feed, rows, k, b0.gen, 1800)
                k = read(feed, rows, k, at - k)
                k, b = bridge_at(feed, rows, robot, k, 1.5)
                k = read_until_spliced(feed, rows, k, b.gen, b.index + b.rows)
                read_to_end(feed, rows, k)
                print(at, f"bridge to {b.v_to:.2f} mm/s, ask at {b.ask_index}, trouble: {feed.trouble!r}", flush=True)
        except AssertionError:
            print(at, "no bridge", flush=True)
        except Exception as exc:  # noqa: BLE001 - the failure this script shows
            print(at, "failed:", repr(exc)[:400], flush=True)


if __name__ == "__main__":
    if "--parts" in sys.argv:
        from nurbs_interp_ros.ros import stream_bridge
        stream_bridge.HIGHER_PARTS = (1.0, 0.5, 0.2, 0.05)
    main(*(int(a) for a in sys.argv[1:4]))
