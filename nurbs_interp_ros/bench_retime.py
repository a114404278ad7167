"""``nurbs_bench`` section 8: the cost of re-timing a running motion (feed override / hold / resume,
``core.retime``), measured in one run beside the normal windowed plan of the same curve.

* re-timing cost: time from a state of the running plan to the first chunk of the re-timed plan
  (``LookaheadConfig(chunk_samples=50)``; it is on the 20 ms reaction budget with the IK), median
  and max over random states and feed scales, beside the normal plan's time to its first chunk;
* time per sample: the re-timed plan's planning time per sample over its first ``SPAN`` samples
  against the normal plan's over its first ``SPAN`` samples, and their ratio.

The butterfly (``data/butterfly.json``) and a long curve (``core.long_curves.butterfly_chain(37)``,
~3 min of motion; its states are taken from the first ``CHAIN_STATES_S`` seconds of its plan).
"""
from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import numpy as np

SPAN = 2000                 # samples timed per plan for the time per sample
CHAIN_STATES_S = 20.0       # the long curve's states: from its first seconds of motion
SCALES = (0.0, 0.2, 0.5, 1.0, 1.5)


def _timed_chunks(planner, samples: int) -> tuple[float, float, int]:
    """(time to the first chunk [s], time to >= samples samples [s], samples taken)."""
    t0 = time.perf_counter()
    first, n = None, 0
    for chunk in planner:
        n += len(chunk)
        if first is None:
            first = time.perf_counter() - t0
        if n >= samples:
            break
    return first, time.perf_counter() - t0, n


def _states(doc, cfg, la, span_samples: int):
    from .core.lookahead import plan_lookahead
    from .core.path_state import state_of_chunk
    out = []
    for chunk in plan_lookahead(doc, cfg, la):
        out.extend(state_of_chunk(chunk, i) for i in range(len(chunk)))
        if len(out) >= span_samples:
            break
    return out[1:-1]


def bench_retime(quick: bool) -> list[dict]:
    from .config import read_document
    from .core.long_curves import butterfly_chain, curvature_samples_for
    from .core.lookahead import LookaheadConfig, plan_lookahead
    from .core.plan import PlannerConfig
    base = json.loads((Path(__file__).resolve().parent / "data" / "butterfly.json").read_text())
    la = LookaheadConfig(chunk_samples=50)
    copies = 37
    cases = (("butterfly", read_document(base), PlannerConfig(), 10 ** 9),
             (f"butterfly x{copies}", read_document(butterfly_chain(base, copies)),
              PlannerConfig(curvature_samples=curvature_samples_for(copies)), int(CHAIN_STATES_S * 1000)))
    n_states = 8 if quick else 40
    rng = np.random.default_rng(14)
    rows = []
    for name, doc, cfg, span in cases:
        normal_first, normal_span, normal_n = _timed_chunks(plan_lookahead(doc, cfg, la), SPAN)
        states = _states(doc, cfg, la, span)
        picks = rng.choice(len(states), size=n_states, replace=False)
        for scale in SCALES:
            firsts, per_sample = [], []
            for p in picks:
                first, total, n = _timed_chunks(plan_lookahead(doc, cfg, la, start=states[p], feed_scale=scale), SPAN)
                firsts.append(first)
                if n >= SPAN // 2:
                    per_sample.append(total / n)
            row = {"curve": name, "feed_scale": scale, "states": len(picks),
                   "first_chunk_median_ms": 1e3 * statistics.median(firsts), "first_chunk_max_ms": 1e3 * max(firsts),
                   "normal_first_chunk_ms": 1e3 * normal_first,
                   "first_over_normal": statistics.median(firsts) / normal_first}
            norm = normal_span / normal_n
            med = statistics.median(per_sample) if per_sample else float("nan")
            row.update({"us_per_sample_retimed": 1e6 * med, "us_per_sample_normal": 1e6 * norm,
                        "per_sample_ratio": med / norm})
            rows.append(row)
    return rows
