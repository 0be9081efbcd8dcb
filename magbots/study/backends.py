"""Where a study's designs run. Every backend takes the same tasks (study, id, values) and
yields each finished row as soon as it is done; the runner writes it and orders the table.

- ``local`` (default): a process pool on this machine (``workers`` processes, spawned so
  that each has its own MuJoCo), or in this process with ``workers=1``.
- ``ray``: tasks on a Ray cluster (the ``.[scale]`` extra): ``address=None`` starts a
  local one, ``"auto"`` or ``"ray://HOST:10001"`` joins a running one. The nodes need
  magbots importable (installed, or shipped with ``runtime_env``).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from magbots.errors import InputError
from magbots.study.evaluate import evaluate

BACKENDS = ("local", "ray")
Task = tuple[Any, int, dict[str, Any]]


def _crashed(task: Task, err: BaseException) -> dict[str, Any]:
    """The row of a design whose worker died (it never returned its own row)."""
    spec, design_id, params = task
    row = {"id": design_id, **params, **{m: None for m in spec.metrics_needed()}}
    row.update(
        feasible=False,
        status="error",
        error=f"worker failed: {type(err).__name__}: {err}".splitlines()[0],
        warnings=0,
        wall_s=0.0,
    )
    return row


class LocalBackend:
    def __init__(self, workers: int | None = None):
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise InputError("--workers", workers, "an integer >= 1")
        self.workers = workers or max(1, os.cpu_count() or 1)
        self._pool: ProcessPoolExecutor | None = None

    def describe(self) -> str:
        return f"local, {self.workers} process{'es' if self.workers > 1 else ''}"

    def run(self, tasks: list[Task]) -> Iterator[dict[str, Any]]:
        if self.workers == 1:
            for t in tasks:
                yield evaluate(*t)
            return
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"))
        futures = {self._pool.submit(evaluate, *t): t for t in tasks}
        try:
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for f in done:
                    task = futures.pop(f)
                    err = f.exception()
                    yield _crashed(task, err) if err is not None else f.result()
        finally:
            for f in futures:
                f.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class RayBackend:
    def __init__(
        self, address: str | None = None, num_cpus: int | None = None, runtime_env: dict | None = None
    ):
        try:
            import ray
        except ImportError:
            raise InputError("--backend", "ray", 'local, or ray after pip install -e ".[scale]"') from None
        self.ray = ray
        self._started = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "configure_logging": False,
            }
            if address:
                kwargs["address"] = address
            elif num_cpus:
                kwargs["num_cpus"] = num_cpus
            if runtime_env:
                kwargs["runtime_env"] = runtime_env
            ray.init(**kwargs)
            self._started = True
        self._remote = ray.remote(num_cpus=1, max_retries=0)(evaluate)
        self._description = f"ray, {ray.cluster_resources().get('CPU', 0):g} CPUs"

    def describe(self) -> str:
        return self._description

    def run(self, tasks: list[Task]) -> Iterator[dict[str, Any]]:
        refs = {self._remote.remote(*t): t for t in tasks}
        try:
            while refs:
                done, _ = self.ray.wait(list(refs), num_returns=1)
                for ref in done:
                    task = refs.pop(ref)
                    try:
                        yield self.ray.get(ref)
                    except Exception as err:  # the worker died or Ray failed the task
                        yield _crashed(task, err)
        finally:
            for ref in refs:
                self.ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._started:
            self.ray.shutdown()
            self._started = False


def make_backend(
    name: str, workers: int | None = None, address: str | None = None
) -> LocalBackend | RayBackend:
    if name == "local":
        if address:
            raise InputError("--address", address, "only with --backend ray")
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(address=address, num_cpus=workers)
    raise InputError("--backend", name, ", ".join(BACKENDS))
