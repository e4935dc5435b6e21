"""Per-stage wall-clock and CPU timings, for the benchmarks."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def timed(timings: dict[str, float] | None, stage: str) -> Iterator[None]:
    """Add the milliseconds the block takes to ``timings[stage]``, and the process's CPU
    milliseconds (all its threads) to ``timings[stage + " cpu"]`` (nothing when ``timings`` is None)."""
    start, cpu = time.perf_counter(), time.process_time()
    yield
    if timings is not None:
        timings[stage] = timings.get(stage, 0.0) + 1000 * (time.perf_counter() - start)
        timings[f"{stage} cpu"] = timings.get(f"{stage} cpu", 0.0) + 1000 * (time.process_time() - cpu)
