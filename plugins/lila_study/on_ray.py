"""Studies on Ray, for studies of hundreds of simulated people: the same episode and practice functions as the
local pool, each Ray worker preparing itself once per plan, so results are identical to the pool's.

Ray is an optional extra (``pip install 'lila[ray]'``); the local process pool stays the default.
"""
from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

from lila_core import ConfigError

from . import study


def _job(plan: study.Plan, name: str, *args: Any) -> Any:
    """Run ``study.<name>(*args)`` in a Ray worker, preparing the worker for ``plan`` first if it is not."""
    if study._worker.get("plan") != plan:
        study._start(plan)
    return getattr(study, name)(*args)


class RayExecutor:
    """``submit(fn, *args)`` -> a Future, like ``concurrent.futures`` executors, on a Ray instance: started here
    with ``workers`` CPUs when no ``address`` is given (and shut down after), else the cluster at ``address``."""

    def __init__(self, plan: study.Plan, workers: int, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise ConfigError("--executor ray: Ray is not installed (pip install 'lila[ray]')") from None
        self.ray, self.plan = ray, plan
        self.started = not ray.is_initialized()
        if self.started:
            options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                       "configure_logging": False}
            if address:
                ray.init(address=address, **options)
            else:
                ray.init(num_cpus=workers, **options)
        self.remote = ray.remote(num_cpus=1)(_job)

    def submit(self, fn: Callable, *args: Any) -> Future:
        return self.remote.remote(self.plan, fn.__name__, *args).future()

    def shutdown(self, cancel_futures: bool = False) -> None:
        """Stop a local instance this started (queued jobs go with it, whatever ``cancel_futures`` says)."""
        if self.started:
            self.ray.shutdown()
