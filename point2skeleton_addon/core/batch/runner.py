"""Running a batch's jobs: in this process, in local worker processes, or as Ray tasks.

The per-file function (``work(job, settings) -> Record``) is the same for every engine; it
reports a user error (a bad file) in its record, so only a crash or a bug reaches the runner,
which records it as a failure (after Ray's retries) and goes on. The manifest is written here,
by the one driver process, as each job ends.
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from typing import Any

from ..threads import THREAD_VARIABLES, set_threads
from .jobs import Job, Plan
from .manifest import Manifest, Record
from .options import BatchOptions

Work = Callable[[Job, Any], Record]


def _failure(job: Job, error: BaseException, seconds: float = 0.0) -> Record:
    message = str(error).strip().splitlines()[-1] if str(error).strip() else ""
    return Record(job.name, "failed", seconds=round(seconds, 3), error=f"{type(error).__name__}: {message}")


def _guarded(work: Work, job: Job, settings: Any) -> Record:
    """``work(job, settings)``, with a crash or bug recorded as a failure instead of raised."""
    start = time.perf_counter()
    try:
        return work(job, settings)
    except Exception as e:
        return _failure(job, e, time.perf_counter() - start)


def _serial(plan: Plan, work: Work, settings: Any) -> Iterator[Record]:
    for job in plan.todo:
        yield _guarded(work, job, settings)


def _processes(plan: Plan, work: Work, settings: Any, options: BatchOptions) -> Iterator[Record]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    context = multiprocessing.get_context("spawn")  # a fresh interpreter: no forked torch or OpenMP state
    with ProcessPoolExecutor(
        options.workers, mp_context=context, initializer=set_threads, initargs=(options.threads,)
    ) as pool:
        futures = {pool.submit(_guarded, work, job, settings): job for job in plan.todo}
        for future in as_completed(futures):
            try:
                yield future.result()
            except Exception as e:  # the worker died (killed, out of memory)
                yield _failure(futures[future], e)


def _ray_task(work: Work, job: Job, settings: Any) -> Record:
    return work(job, settings)


def _ray(plan: Plan, work: Work, settings: Any, options: BatchOptions) -> Iterator[Record]:
    try:
        import ray
    except ImportError:
        from ..errors import InputError

        raise InputError("--engine ray needs Ray: pip install 'point2skeleton[cluster]'") from None
    threads = dict.fromkeys(THREAD_VARIABLES, str(options.threads))  # each Ray worker's, as set_threads sets them
    started = not ray.is_initialized()
    if started:
        ray.init(
            address=options.address,
            include_dashboard=False,
            log_to_driver=False,
            runtime_env={"env_vars": threads},
        )
    try:
        task = ray.remote(num_cpus=options.task_cpus, max_retries=options.task_retries, retry_exceptions=True)(
            _ray_task
        )
        pending = {task.remote(work, job, settings): job for job in plan.todo}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as e:  # retried task_retries times, then recorded
                    yield _failure(job, getattr(e, "cause", None) or e)
    finally:
        if started:
            ray.shutdown()


def run(
    plan: Plan, work: Work, settings: Any, options: BatchOptions, *, log=sys.stderr, desc: str = "skeletonize"
) -> Counter:
    """Run ``plan``'s jobs by ``work(job, settings)`` (a module-level function, so that workers
    can import it; ``settings`` must pickle), record each in the manifest (the done ones as
    "skipped") and report progress: a bar with an ETA (tqdm, named ``desc``) on a terminal, a
    line per input in a log. Returns the count of each status of this run, plus "failed before" (not retried).

    Raises:
        InputError: ``--engine ray`` without Ray installed.
    """
    from tqdm import tqdm

    counts: Counter = Counter()
    counts["failed before"] = len(plan.failed_before)
    if options.engine == "ray":
        records = _ray(plan, work, settings, options)
    elif options.workers > 1 and len(plan.todo) > 1:
        records = _processes(plan, work, settings, options)
    else:
        set_threads(options.threads)  # K workers of one thread each do not oversubscribe K cores
        records = _serial(plan, work, settings)
    terminal = hasattr(log, "isatty") and log.isatty()
    with Manifest(plan.manifest) as manifest:
        for job in plan.done:
            manifest.write(Record(job.name, "skipped"))
            counts["skipped"] += 1
        bar = tqdm(total=len(plan.todo), desc=desc, unit="file", file=log, disable=not terminal)
        for i, record in enumerate(records, 1):
            manifest.write(record)
            counts[record.status] += 1
            bar.update()
            if record.status == "failed":
                tqdm.write(f"error: {record.input}: {record.error}", file=log)
            for w in record.warnings:
                tqdm.write(f"warning: {record.input}: {w}", file=log)
            if not terminal:
                print(f"[{i}/{len(plan.todo)}] {record.input}: {record.status} in {record.seconds:.2f} s", file=log)
        bar.close()
    return counts


def summary(counts: Counter, plan: Plan, output: str) -> str:
    """One line for the end of a batch: this run's statuses of ``plan.total`` inputs written into
    ``output``, and where the manifest is."""
    before = counts["failed before"]
    return (
        f"{counts['done']} done, {counts['skipped']} skipped (done before), {counts['failed']} failed"
        + (f", {before} failed before (--retry-failed runs them again)" if before else "")
        + f" of {plan.total} inputs into {output}; manifest {plan.manifest}"
    )
