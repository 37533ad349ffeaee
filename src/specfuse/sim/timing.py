"""Timing of the onboard loop (the paper's Table II): per-module latency and peak memory.

One trial runs in a fresh process (``spawn``), so its peak resident memory is that of a
process importing the package and flying one landing, not of whatever called it. The
process holds the onboard stack plus the simulated world and plant that feed it; the latter
are small (the plant is 18 numbers, the world a few thousand wave components).
Per-module times are measured inside the stack's cycle (``time.perf_counter``).
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

from specfuse.sim.trial import TrialConfig, run_trial


def _timed(config: TrialConfig) -> dict:
    row = run_trial(config).to_dict()
    return {**row["module_ms"], "cycle": row["cycle_ms"], "peak_rss_mb": row["peak_rss_mb"], "wall_s": row["wall_s"]}


def onboard_timing(config: TrialConfig) -> dict:
    """``{module: {median, p99}}`` in ms, ``peak_rss_mb`` and ``wall_s`` of one trial in a fresh process."""
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(_timed, config).result()
