"""Dask as a backend of ``run_all``: the runs on a Dask cluster as a ``concurrent.futures.Executor``
(``DaskExecutor``), their progress through Dask's event topics."""
from __future__ import annotations

import collections
import uuid
from concurrent.futures import Executor

from .parallel import check_workers


class _TopicSink:
    """Picklable: a Dask worker's progress reports, as events on a topic (sent in the background,
    never blocking the run)."""

    def __init__(self, topic: str):
        self.topic = topic

    def put(self, item) -> None:
        from distributed import get_worker
        try:
            worker = get_worker()
        except ValueError:  # not on a Dask worker (e.g. a test calling the job directly): no report
            return
        worker.log_event(self.topic, [int(item[0]), float(item[1])])


class _TopicChannel:
    """Progress of Dask workers: they log events on a topic of their own (``sink``), this process
    collects them (``drain()``: the (job, weighted steps) reports since the last call)."""

    def __init__(self, client):
        self.client, self.topic = client, f"wwtp-bench-progress-{uuid.uuid4().hex}"
        self.sink = _TopicSink(self.topic)
        self._events: collections.deque = collections.deque()
        client.subscribe_topic(self.topic, lambda event: self._events.append(tuple(event[1])))

    def drain(self) -> list:
        out = []
        while self._events:
            out.append(self._events.popleft())
        return out

    def close(self) -> None:
        try:
            self.client.unsubscribe_topic(self.topic)
        except Exception:  # the client already closed: nothing to unsubscribe
            pass


DASK_CONNECT_TIMEOUT_S = 5.0


class DaskExecutor(Executor):
    """The runs on a Dask cluster, as a ``concurrent.futures.Executor`` for ``run_all``.

    ``target``: 'local' (a ``LocalCluster`` on this machine: ``workers`` processes of one thread
    each, default all cores), the address of a running scheduler ('tcp://host:8786', 'host:8786'),
    or a ``distributed.Client``. An address that does not answer within ``connect_timeout_s`` [s]
    raises ConnectionError naming it. ``close()`` (also at exit, and ``shutdown``) closes the client
    and a cluster it started; a client given to it is left open. Progress reaches the bar through
    Dask's event topics (``progress_channel``).
    """

    def __init__(self, target="local", *, workers: int | None = None,
                 connect_timeout_s: float = DASK_CONNECT_TIMEOUT_S):
        try:
            import distributed
        except ImportError:
            raise ImportError("Dask is not installed: pip install 'wwtp-bench[dask]' (dask[distributed])") from None
        self.cluster, self._own_client = None, True
        if isinstance(target, distributed.Client):
            self.client, self._own_client, self.address = target, False, target.scheduler.address
        elif target == "local":
            self.cluster = distributed.LocalCluster(n_workers=check_workers(workers), threads_per_worker=1,
                                                    processes=True, dashboard_address=":0")  # any free port
            self.client, self.address = distributed.Client(self.cluster), self.cluster.scheduler_address
        elif isinstance(target, str) and target.strip():
            if workers is not None:
                raise ValueError(f"workers={workers}: the size of the cluster at {target} is set by its workers "
                                 "(dask worker ... --nworkers N); give workers only for 'local'")
            self.address = target.strip()
            try:
                self.client = distributed.Client(self.address, timeout=connect_timeout_s)
            except Exception as exc:  # refused, unresolvable, timed out, not a Dask scheduler
                raise ConnectionError(f"no Dask scheduler answered at {self.address} within {connect_timeout_s:g} s "
                                      f"({type(exc).__name__}: {str(exc)[:200]}); start one with `dask scheduler` "
                                      "and give the address it prints") from None
        else:
            raise ValueError(f"Dask target must be 'local', a scheduler address or a distributed.Client, "
                             f"got {target!r}")
        self._executor = self.client.get_executor(pure=False)
        self._closed = False
        import atexit
        atexit.register(self.close)

    def threads_per_worker(self) -> dict:
        """{worker address: threads} of the workers connected now."""
        return {a: int(w.get("nthreads", 1)) for a, w in self.client.scheduler_info().get("workers", {}).items()}

    def submit(self, fn, /, *args, **kwargs):
        return self._executor.submit(fn, *args, **kwargs)

    def progress_channel(self) -> _TopicChannel:
        """The workers' progress reports as events on a new topic (``sink`` for them, ``drain()`` here)."""
        return _TopicChannel(self.client)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        if cancel_futures or not wait:
            self._executor.shutdown(wait=False)
        self.close()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._own_client:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def __repr__(self) -> str:
        return f"DaskExecutor({self.address})"


__all__ = ["DaskExecutor", "DASK_CONNECT_TIMEOUT_S"]
