"""Where the chunks run: in this process one after the other (`--scheduler none`), or on Dask:
an in-process `distributed.LocalCluster` (one single-threaded worker process per core, numba
single-threaded in each: NUMBA_NUM_THREADS=1 in the workers' environment) or a running cluster
(`--scheduler tcp://HOST:8786`).

A chunk is a pure function of its samples (work.run_chunk), so Dask may run it anywhere and
again: a chunk whose worker died is rerun elsewhere (the scheduler's allowed-failures, 3 by
default) and gives the same numbers. Results are put back in sample order, whatever order the
chunks complete in.
"""
from __future__ import annotations

import logging
import math
import os
import sys
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from mr_halfcar_ros.offline.cli import CommandError, UsageError
from mr_halfcar_ros.offline.montecarlo.sampling import Sample
from mr_halfcar_ros.offline.montecarlo.work import Plan, SampleResult, run_chunk

KEY_PREFIX = "montecarlo-chunk"
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
# The chunk runs on a worker thread while the worker's event loop runs on its main thread: each
# time that loop wakes it takes the GIL from the chunk (the batch engine is a Python loop over
# samples), and on a loaded machine the chunk then waits to be scheduled again. So the workers
# run without what only feeds the dashboard: no statistical profiler (a thread sampling the
# task's stack every 10 ms), the event-loop health tick every 1 s instead of 20 ms, the system
# monitor every 2 s instead of 0.5 s. Heartbeats, the memory monitor and task handling are as
# Dask sets them. The nanny hands this config over to its worker.
WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "1s",
                 "distributed.admin.system-monitor.interval": "2s",
                 "distributed.worker.memory.monitor-interval": "1s"}
CHUNKS_PER_WORKER = 4       # enough to balance the load; a lost chunk costs ~1/4 of a worker's


def cpu_count() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:              # not Linux
        return os.cpu_count() or 1


def chunk_size(n_samples: int, n_workers: int) -> int:
    """Samples per chunk when not given: about CHUNKS_PER_WORKER chunks per worker."""
    return max(1, math.ceil(n_samples / (CHUNKS_PER_WORKER * max(1, n_workers))))


def chunks(samples: Sequence[Sample], size: int) -> list[list[Sample]]:
    if size < 1:
        raise ValueError("chunk size must be >= 1")
    return [list(samples[i:i + size]) for i in range(0, len(samples), size)]


def _bar(total: int, show: bool) -> Any:
    from tqdm import tqdm
    return tqdm(total=total, desc="montecarlo", unit="sample", disable=not show, file=sys.stderr)


def _ordered(results: Sequence[SampleResult], n: int) -> list[SampleResult]:
    by_index = {r.index: r for r in results}
    if sorted(by_index) != list(range(n)):
        raise RuntimeError(f"expected samples 0..{n - 1}, got {len(by_index)}")
    return [by_index[i] for i in range(n)]


def run_plain(samples: Sequence[Sample], plan: Plan, size: int, progress: bool = False
              ) -> list[SampleResult]:
    """Every chunk in this process, in order: no Dask at all (the reference run)."""
    out: list[SampleResult] = []
    with _bar(len(samples), progress) as bar:
        for chunk in chunks(samples, size):
            out += run_chunk(chunk, plan)
            bar.update(len(chunk))
    return _ordered(out, len(samples))


def run_dask(client: Any, samples: Sequence[Sample], plan: Plan, size: int,
             progress: bool = False) -> list[SampleResult]:
    """Every chunk as one Dask task on `client`'s cluster; tqdm over the completed futures."""
    from distributed import as_completed
    from distributed.scheduler import KilledWorker
    run = uuid.uuid4().hex[:8]
    futures = [client.submit(run_chunk, chunk, plan, key=f"{KEY_PREFIX}-{run}-{i:05d}",
                             pure=False)
               for i, chunk in enumerate(chunks(samples, size))]
    out: list[SampleResult] = []
    try:
        with _bar(len(samples), progress) as bar:
            for future in as_completed(futures):
                part = future.result()
                out += part
                bar.update(len(part))
    except KilledWorker as exc:
        raise CommandError(f"{exc.task}: {exc.allowed_failures + 1} workers died running this "
                           f"chunk (distributed.scheduler.allowed-failures); out of memory?"
                           ) from None
    finally:
        for future in futures:
            future.release()
    return _ordered(out, len(samples))


@contextmanager
def local_cluster(n_workers: int, config: dict[str, Any] | None = None) -> Iterator[Any]:
    """A Client on an in-process LocalCluster: n single-threaded worker processes, numba
    single-threaded in each, on 127.0.0.1, with WORKER_CONFIG (or `config`); its HTTP server
    (the dashboard, where bokeh is installed) on a free port, so that several runs on one
    machine do not fight for 8787."""
    import dask
    from distributed import Client, LocalCluster
    with dask.config.set(WORKER_CONFIG if config is None else config), \
            LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                         host="127.0.0.1", dashboard_address=":0", env=dict(WORKER_ENV),
                         silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


def check_address(address: str) -> str:
    if "://" not in address or not address.split("://", 1)[1]:
        raise UsageError(f"--scheduler {address!r}: expected none or an address such as "
                         f"tcp://HOST:8786")
    return address


@contextmanager
def remote_cluster(address: str, timeout: float) -> Iterator[Any]:
    """A Client on a running scheduler, or CommandError if it cannot be reached in `timeout`."""
    from distributed import Client
    try:
        client = Client(check_address(address), timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CommandError(f"--scheduler {address}: cannot reach the Dask scheduler "
                           f"({reason})") from None
    with client:
        yield client


def worker_count(client: Any) -> int:
    """Threads on the cluster (each runs one chunk at a time)."""
    return max(1, sum(client.nthreads().values()))
