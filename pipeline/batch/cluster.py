"""The Dask cluster of a batch: a local cluster of worker processes, or a remote scheduler."""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from converters.errors import InputError

__all__ = ["ClusterInfo", "available_cores", "host_of", "open_cluster"]


def host_of(address: str) -> str:
    """Return the host of a Dask address like ``tcp://10.0.0.1:40123``."""
    rest = address.split("://", 1)[-1]
    return rest.rsplit(":", 1)[0] if ":" in rest else rest


def available_cores() -> int:
    """Return the CPU cores this process may run on (affinity mask, else ``os.cpu_count``)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class ClusterInfo:
    """Where the jobs run: the scheduler address, workers, task threads, Numba thread plan."""

    scheduler: str
    local: bool
    n_workers: int
    n_threads: int
    numba_threads: tuple[tuple[str, int], ...]


def _numba_plan(client: Any) -> tuple[tuple[str, int], ...]:
    """Return (host, Numba threads per task) = cores of the host // task threads on it."""
    workers = client.scheduler_info()["workers"]
    cores = client.run(available_cores)
    threads: dict[str, int] = {}
    host_cores: dict[str, int] = {}
    for address, info in workers.items():
        host = host_of(address)
        threads[host] = threads.get(host, 0) + int(info.get("nthreads", 1))
        host_cores[host] = max(host_cores.get(host, 1), int(cores.get(address, 1)))
    return tuple(sorted((h, max(1, host_cores[h] // max(threads[h], 1))) for h in threads))


@contextlib.contextmanager
def open_cluster(
    scheduler: str | None, workers: int | None, local_directory: Path | None = None
) -> Iterator[tuple[Any, ClusterInfo]]:
    """Yield (a ``distributed.Client``, ClusterInfo): a LocalCluster, or ``scheduler``'s.

    ``local_directory``: the LocalCluster's scratch folder (default: Dask's, in the system
    temporary folder).
    """
    import distributed

    dd: Any = distributed  # distributed's API is untyped
    stack = contextlib.ExitStack()
    if scheduler is not None:
        try:
            client = dd.Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise InputError("--scheduler", f"cannot connect to {scheduler}: {exc}") from None
        try:
            if not client.scheduler_info()["workers"]:
                try:
                    client.wait_for_workers(1, timeout=60)
                except TimeoutError:
                    raise InputError(
                        "--scheduler", f"{scheduler} has no worker after 60 s"
                    ) from None
            info = client.scheduler_info()["workers"]
            yield client, ClusterInfo(
                scheduler=scheduler, local=False, n_workers=len(info),
                n_threads=sum(int(w.get("nthreads", 1)) for w in info.values()),
                numba_threads=_numba_plan(client),
            )  # fmt: skip
        finally:
            client.close()
        return
    cores = available_cores()
    n = workers if workers is not None else cores
    if n < 1:
        raise InputError("--workers", f"must be >= 1, got {n}")
    per = max(1, cores // n)
    env = {
        "NUMBA_NUM_THREADS": str(per),
        "NUMBA_THREADING_LAYER": os.environ.get("NUMBA_THREADING_LAYER", "workqueue"),
        "OMP_NUM_THREADS": "1",
    }
    if local_directory is not None:  # Dask's own lock files too: nothing outside it is left
        import dask

        stack.enter_context(dask.config.set({"temporary-directory": str(local_directory)}))
    try:
        cluster = dd.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.ERROR, env=env,
            **({"local_directory": str(local_directory)} if local_directory is not None else {}),
        )  # fmt: skip
    except BaseException:
        stack.close()
        raise
    try:
        client = dd.Client(cluster)
        try:
            client.wait_for_workers(n, timeout=120)
            yield client, ClusterInfo(
                scheduler=str(cluster.scheduler_address), local=True, n_workers=n, n_threads=n,
                numba_threads=_numba_plan(client),
            )  # fmt: skip
        finally:
            client.close()
    finally:
        cluster.close()
        stack.close()
