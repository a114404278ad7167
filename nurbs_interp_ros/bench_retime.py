"""``nurbs_bench`` section 8: the cost of re-timing a running motion (feed override / hold / resume,
``core.retime``), measured in one run beside the normal windowed plan of the same curve.

The job's setting (``robot.stream_job``): chunks of ``CHUNK`` samples, the re-timed plan's first of
``RETIME_FIRST_CHUNK``, no records. The running plan fills the job's piece cache
(``core.curve_pieces.PieceCache``); at each picked state it is ``LAG`` samples ahead of the state
(the node re-times setpoints it holds, up to ~2 s behind the planning), and the state is re-timed
at every feed scale:

* re-timing cost: time from the state to the first chunk of the re-timed plan with the job's piece
  cache (``first_chunk_*``) and without (pieces cut and segmented at the state, ``nocache_*``),
  median and max over the states, beside the normal plan's time to its first chunk; it is on the
  20 ms reaction budget with the IK;
* time per sample: the re-timed plan's (with the cache) over its first ``SPAN`` samples against the
  normal plan's over its first ``SPAN`` samples, and their ratio; ``cache_pieces_max``: the most
  pieces the cache held.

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
LAG = 1000                  # the running plan's samples beyond the state re-timed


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


def _retimings(doc, cfg, la, picks, span: int):
    """{scale: [(first with cache, first without, time per sample with cache or None)]}, the most
    pieces the cache held: the running plan with the job's cache, re-timed LAG samples behind it."""
    from .core.curve_pieces import PieceCache
    from .core.lookahead import plan_lookahead
    from .core.path_state import state_of_chunk
    from .robot.stream_job import PIECE_CACHE_SECONDS
    cache = PieceCache(PIECE_CACHE_SECONDS * doc.limits.feedrate)
    out, states, todo, held = {s: [] for s in SCALES}, [], sorted(int(p) for p in picks), 0
    for chunk in plan_lookahead(doc, cfg, la, pieces=cache):
        states.extend(state_of_chunk(chunk, i) for i in range(len(chunk)))
        held = max(held, len(cache))
        while todo and (len(states) >= todo[0] + LAG or chunk.last):
            st = states[todo.pop(0)]
            for scale in SCALES:
                nocache = _timed_chunks(plan_lookahead(doc, cfg, la, start=st, feed_scale=scale), 1)[0]
                first, total, n = _timed_chunks(plan_lookahead(doc, cfg, la, start=st, feed_scale=scale,
                                                               pieces=cache), SPAN)
                out[scale].append((first, nocache, total / n if n >= SPAN // 2 else None))
                held = max(held, len(cache))
        if not todo or len(states) >= span + LAG:
            break
    return out, held


def bench_retime(quick: bool) -> list[dict]:
    from .config import read_document
    from .core.long_curves import butterfly_chain, curvature_samples_for
    from .core.lookahead import LookaheadConfig, plan_lookahead
    from .core.plan import PlannerConfig
    from .robot.stream_job import CHUNK, RETIME_FIRST_CHUNK
    base = json.loads((Path(__file__).resolve().parent / "data" / "butterfly.json").read_text())
    la = LookaheadConfig(chunk_samples=CHUNK, first_chunk_samples=RETIME_FIRST_CHUNK, keep_records=False)
    copies = 37
    cases = (("butterfly", read_document(base), PlannerConfig(), 10 ** 9),
             (f"butterfly x{copies}", read_document(butterfly_chain(base, copies)),
              PlannerConfig(curvature_samples=curvature_samples_for(copies)), int(CHAIN_STATES_S * 1000)))
    n_states = 8 if quick else 40
    rng = np.random.default_rng(14)
    rows = []
    for name, doc, cfg, span in cases:
        normal_first, normal_span, normal_n = _timed_chunks(plan_lookahead(doc, cfg, la), SPAN)
        total = sum(len(c) for c in plan_lookahead(doc, cfg, la)) if span >= 10 ** 9 else span
        picks = rng.choice(np.arange(1, min(span, total - 1)), size=n_states, replace=False)
        found, held = _retimings(doc, cfg, la, picks, span)
        norm = normal_span / normal_n
        for scale in SCALES:
            firsts, nocache = [r[0] for r in found[scale]], [r[1] for r in found[scale]]
            per_sample = [r[2] for r in found[scale] if r[2] is not None]
            med = statistics.median(per_sample) if per_sample else float("nan")
            rows.append({"curve": name, "feed_scale": scale, "states": len(firsts),
                         "first_chunk_median_ms": 1e3 * statistics.median(firsts),
                         "first_chunk_max_ms": 1e3 * max(firsts),
                         "nocache_median_ms": 1e3 * statistics.median(nocache), "nocache_max_ms": 1e3 * max(nocache),
                         "normal_first_chunk_ms": 1e3 * normal_first,
                         "us_per_sample_retimed": 1e6 * med, "us_per_sample_normal": 1e6 * norm,
                         "per_sample_ratio": med / norm, "cache_pieces_max": held})
    return rows
