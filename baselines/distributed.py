"""The suite on Ray: chunks of episodes as Ray tasks, on this machine or a cluster.

Ray is imported here only, and only when asked for (``pip install "hrm-gym[ray]"``). Every
machine of a cluster needs the project installed, as the tasks import it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from baselines.results import EpisodeResult

__all__ = ["run_on_ray", "init_ray"]

#: Times Ray reruns a task whose worker died (a killed process, a lost node).
TASK_RETRIES = 3


def init_ray(address: str | None = None, num_cpus: int | None = None) -> tuple[Any, bool]:
    """Start a local Ray (``address=None``; ``num_cpus`` of this machine's cores) or join ``address``.

    Returns:
        The ``ray`` module, and whether this call started it (a Ray already running is used as it is).
    """
    try:
        import ray
    except ImportError as exc:
        raise ImportError('--ray needs Ray: pip install "hrm-gym[ray]"') from exc
    if ray.is_initialized():
        return ray, False
    if address is None:
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=address, log_to_driver=False)
    return ray, True


def run_on_ray(
    work: list[tuple[Any, list[Any]]],
    sink: Callable[[list[EpisodeResult]], None],
    address: str | None = None,
    num_cpus: int | None = None,
) -> None:
    """Run every ``(policy spec, episodes)`` chunk as a Ray task; hand each result to ``sink`` as it finishes."""
    from baselines.evaluate import run_chunk

    ray, started = init_ray(address, num_cpus)
    try:
        task = ray.remote(num_cpus=1, max_retries=TASK_RETRIES)(run_chunk)
        pending = [task.remote(spec, episodes) for spec, episodes in work]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            sink(ray.get(ready[0]))
    finally:
        if started:
            ray.shutdown()
