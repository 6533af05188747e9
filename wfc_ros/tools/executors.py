"""Where a campaign's seeds run: this process, a process pool (``--jobs``) or a Dask cluster
(``--scheduler ADDRESS``, or ``local:N`` for a LocalCluster of N worker processes).

Every way yields (seed, rows, error) as the seeds finish: a seed that raised gives its reason
and no rows, and the others go on. The runs themselves are the same function on the same
inputs, so the rows do not depend on where they ran."""
from __future__ import annotations

import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed

LOCAL_PREFIX = "local:"


class SchedulerError(ValueError):
    """A --scheduler that cannot be used (bad address, no dask, unreachable)."""


def reason_of(exc: BaseException) -> str:
    """A failed run's or seed's reason: the exception and where it was raised."""
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" (at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
    return f"{type(exc).__name__}: {exc}{where}"


def parse_scheduler(address: str) -> tuple[str, int | None]:
    """('local', N) for local:N; (address, None) for a scheduler to connect to."""
    if address.startswith(LOCAL_PREFIX):
        n = address[len(LOCAL_PREFIX):]
        if not n.isdigit() or int(n) < 1:
            raise SchedulerError(f"--scheduler {address}: local:N needs N >= 1 workers")
        return "local", int(n)
    if not address or any(c.isspace() for c in address):
        raise SchedulerError(f"--scheduler {address!r}: give the scheduler's address (tcp://HOST:8786) or local:N")
    return address, None


def dask_client(address: str, connect_timeout_s: float = 20.0):
    """A dask.distributed Client, and the LocalCluster it owns for local:N (else None)."""
    kind, n = parse_scheduler(address)
    try:
        from distributed import Client, LocalCluster
    except ImportError as e:
        raise SchedulerError("--scheduler needs dask distributed: make .venv/.stamp-dask "
                             "(pip install -r requirements-dask.txt -c constraints.txt)") from e
    if kind == "local":
        # one task at a time per worker process, as under --jobs; the workers keep this
        # process's environment (Dask would set one BLAS thread and an eager malloc trim) and
        # do not sample their tasks' stacks every 10 ms (its profiler, a cost on Python-bound runs)
        import dask
        with dask.config.set({"distributed.nanny.pre-spawn-environ": {},
                              "distributed.worker.profile.enabled": False}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
        return Client(cluster), cluster
    try:
        return Client(kind, timeout=f"{connect_timeout_s}s"), None
    except (OSError, TimeoutError) as e:
        raise SchedulerError(f"--scheduler {address}: cannot reach the Dask scheduler: {e}") from e


def run_seeds(fn, spec: dict, seeds: list[int], jobs: int = 1, scheduler: str | None = None,
              info: dict | None = None):
    """fn(spec, seed) of every seed; yields (seed, rows, error) as each finishes. With a
    scheduler, ``info`` gets its address and its number of workers."""
    if scheduler:
        yield from _on_dask(fn, spec, seeds, scheduler, {} if info is None else info)
    elif jobs <= 1:
        for s in seeds:
            try:
                yield s, fn(spec, s), ""
            except Exception as e:   # noqa: BLE001 - reported with its seed; the others go on
                yield s, None, reason_of(e)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(fn, spec, s): s for s in seeds}
            for fut in as_completed(futures):
                try:
                    yield futures[fut], fut.result(), ""
                except Exception as e:   # noqa: BLE001
                    yield futures[fut], None, reason_of(e)


def _on_dask(fn, spec, seeds, scheduler, info, wait_for_workers_s: float = 60.0):
    from distributed import as_completed as dask_completed
    client, cluster = dask_client(scheduler)
    try:
        try:
            client.wait_for_workers(1, timeout=wait_for_workers_s)
        except TimeoutError as e:
            raise SchedulerError(f"--scheduler {scheduler}: no worker joined in {wait_for_workers_s:g} s") from e
        info.update(address=scheduler, workers=len(client.scheduler_info()["workers"]))
        futures = {client.submit(fn, spec, s, key=f"wfc-seed-{s}-{time.time_ns()}", pure=False): s for s in seeds}
        for fut in dask_completed(futures):
            s = futures[fut]
            try:
                yield s, fut.result(), ""
            except Exception as e:   # noqa: BLE001 - a worker's exception, re-raised here
                yield s, None, reason_of(e)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class Progress:
    """A progress bar on stderr, one line per finished seed: runs done, failed and remaining."""

    def __init__(self, seeds: int, runs_per_seed: int, say=None, width: int = 24):
        self.total, self.per_seed, self.width = seeds * runs_per_seed, runs_per_seed, width
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.say = say or (lambda msg: print(msg, file=sys.stderr, flush=True))

    def line(self, what: str) -> str:
        n = self.done + self.failed
        fill = round(self.width * n / self.total) if self.total else self.width
        return (f"[campaign] {what} [{'#' * fill}{'.' * (self.width - fill)}] runs: {self.done} done, "
                f"{self.failed} failed, {self.total - n} remaining ({time.perf_counter() - self.t0:.0f} s)")

    def update(self, seed: int, failed: list) -> None:
        """Seed ``seed`` finished with ``failed`` = [(scenario, policy, reason)] (scenario None:
        the whole seed failed)."""
        whole = any(f[0] is None for f in failed)
        n_failed = self.per_seed if whole else len(failed)
        self.failed += n_failed
        self.done += self.per_seed - n_failed
        if not failed:
            what = f"seed {seed} done"
        elif whole:
            what = f"seed {seed} failed: {failed[0][2]}"
        else:
            what = f"seed {seed}: " + "; ".join(f"{sc}/{po} failed: {why}" for sc, po, why in failed)
        self.say(self.line(what))
