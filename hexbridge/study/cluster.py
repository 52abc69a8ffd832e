"""The Dask side of a study: the client (a local cluster of single-threaded worker
processes, or an existing scheduler), made when first needed and closed quietly."""

from __future__ import annotations

from typing import Any

from ..errors import StudyError
from .spec import check_scheduler_address

WORKER_RETRIES = 1  # a task whose worker process dies (SUMO crash) is tried once more
LOCAL_CONNECT_TIMEOUT = "600s"


def slots(client: Any) -> int:
    """Worker threads of the cluster now (at least 1: tasks wait for workers to join)."""
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:  # noqa: BLE001 - scheduler busy or gone: keep one in flight
        return 1


def _client(workers: int, scheduler: str | None):
    """A Dask client: a LocalCluster of ``workers`` single-threaded processes, or the
    scheduler at ``scheduler``. Returns (client, cluster-or-None)."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler is not None:  # "" is a bad address, not the local cluster
        check_scheduler_address(scheduler)
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise StudyError(f"cannot connect to the Dask scheduler at {scheduler}: "
                             f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
    import dask

    # ':0': a free port for the dashboard (the default 8787 clashes with other clusters).
    # A worker restarted after a crash (a SUMO segfault) must reach the scheduler within
    # the connect timeout, or its nanny gives up and the local cluster has a worker less
    # for good; seen at a load average of 20 on 2 cores with the default 30 s, where all
    # workers were lost and the study waited for ever. The nannies keep this setting.
    # (the nannies pass their `config` to every worker they start, restarts included;
    # a dask.config.set around LocalCluster reaches the first workers only)
    with dask.config.set({"distributed.scheduler.allowed-failures": WORKER_RETRIES}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR,
                               config={"distributed.comm.timeouts.connect":
                                       LOCAL_CONNECT_TIMEOUT})
    try:
        client = Client(cluster)
        client.register_plugin(_ignore_sigint_plugin(), name="hexbridge-ignore-sigint")
        return client, cluster
    except BaseException:
        cluster.close()
        raise


def _quiet_worker_shutdown(client: Any) -> None:
    """Before a local cluster closes, its workers log only critical errors: a worker whose
    heartbeat meets the closing scheduler logs "Failed to communicate with scheduler
    during heartbeat" with a traceback (an ERROR of distributed's), which is shutdown
    noise after every run has been collected, not a failure (seen in the fault drills
    on a loaded machine, 2 times in 60)."""
    import logging

    try:
        client.run(_set_distributed_log_level, logging.CRITICAL)
    except Exception:  # noqa: BLE001 - a worker that is gone already logs nothing more
        pass


def _set_distributed_log_level(level: int) -> None:
    import logging

    logging.getLogger("distributed").setLevel(level)


def _ignore_sigint_plugin():
    """A worker plugin (built here so that importing hexbridge.study stays light)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class IgnoreSigint(WorkerPlugin):
        """Ctrl-C reaches the whole process group: local workers leave it to the client,
        which closes the cluster (unfinished runs stay incomplete and rerun on resume)."""

        def setup(self, worker) -> None:
            import signal

            try:
                signal.signal(signal.SIGINT, signal.SIG_IGN)
            except ValueError:  # not the worker's main thread: keep the default
                pass

    return IgnoreSigint()


class StudyDask:
    """The study's Dask client (and local cluster), made when first needed."""

    def __init__(self, workers: int, scheduler: str | None):
        self.workers, self.scheduler = workers, scheduler
        self.client: Any = None
        self.cluster: Any = None

    def get(self) -> Any:
        if self.client is None:
            self.client, self.cluster = _client(self.workers, self.scheduler)
        return self.client

    def close(self) -> None:
        """Close the client and the local cluster (once; a second call does nothing)."""
        client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
        if client is not None:
            if cluster is not None:
                _quiet_worker_shutdown(client)
            client.close()
        if cluster is not None:
            cluster.close()
