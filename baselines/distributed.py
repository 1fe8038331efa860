"""The suite on Ray: chunks of episodes as Ray tasks, on this machine or a cluster.

Ray is imported here only, and only when asked for (``pip install "hrm-gym[ray]"``). Every
machine of a cluster needs the project installed, as the tasks import it.
"""

from __future__ import annotations

import ipaddress
import socket
from collections.abc import Callable
from typing import Any
from urllib.parse import urlsplit

from baselines.results import EpisodeResult

__all__ = ["run_on_ray", "init_ray", "check_ray_address", "probe_ray_address"]

#: Loopback, private (RFC 1918, IPv6 unique local) and link-local networks: where a cluster may be.
#: Spelled out, as ``ipaddress``'s ``is_private`` also admits reserved ranges such as documentation nets.
_TRUSTED_NETWORKS = tuple(
    ipaddress.ip_network(net)
    for net in (
        "127.0.0.0/8", "10.0.0.0/8", "172.16.0.0/12", "192.168.0.0/16", "169.254.0.0/16",
        "::1/128", "fc00::/7", "fe80::/10",
    )
)  # fmt: skip

#: Times Ray reruns a task whose worker died (a killed process, a lost node).
TASK_RETRIES = 3


def check_ray_address(address: str, allow_public: bool = False) -> None:
    """Refuse a Ray address outside a private network unless ``allow_public``.

    Ray does not authenticate its clients: whoever reaches a cluster's ports runs code as
    its user, so a cluster belongs on a private network (see ``SECURITY.md``). ``address``
    is ``auto`` (the cluster this machine has joined), ``HOST``, ``HOST:PORT`` or
    ``ray://HOST:PORT``; a host name is resolved and every address it resolves to must be
    loopback, private or link-local.

    Raises:
        ValueError: An address that is empty, malformed, does not resolve, or is public.
    """
    if address == "auto":
        return
    host, _ = _ray_endpoint(address)
    try:
        ips = {ipaddress.ip_address(host)}
    except ValueError:
        try:
            ips = {ipaddress.ip_address(info[4][0]) for info in socket.getaddrinfo(host, None)}
        except (OSError, UnicodeError) as exc:
            raise ValueError(f"Ray address {address!r}: the host {host!r} does not resolve ({exc})") from exc
    public = sorted(str(ip) for ip in ips if not any(ip in net for net in _TRUSTED_NETWORKS))
    if public and not allow_public:
        raise ValueError(
            f"Ray address {address!r} is public ({', '.join(public)}): Ray runs whatever reaches its ports, "
            "so use a loopback, private or link-local address (see SECURITY.md), or pass --allow-public-ray"
        )


def probe_ray_address(address: str, timeout: float = 3.0) -> None:
    """Raise ``ValueError`` unless something accepts a TCP connection at a Ray address within ``timeout`` [s].

    ``ray.init`` waits minutes on an address where nothing listens; this answers in seconds.
    ``auto`` is left to Ray (it names the cluster this machine has joined). The port defaults
    to Ray's: 10001 for a ``ray://`` client address, 6379 otherwise.
    """
    if address == "auto":
        return
    host, port = _ray_endpoint(address)
    port = port or (10001 if address.startswith("ray://") else 6379)
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise ValueError(
            f"Ray address {address!r}: nothing answers at {host}:{port} within {timeout:g} s ({exc}); "
            "is the cluster up (ray start --head)?"
        ) from exc


def _ray_endpoint(address: str) -> tuple[str, int | None]:
    """The host and port (``None`` if not given) of ``HOST``, ``HOST:PORT``, ``[IPV6]:PORT`` or ``SCHEME://HOST:PORT``."""
    text = address.strip()
    parts = urlsplit(text if "://" in text else f"ray://{text}")
    try:
        host, port = parts.hostname, parts.port  # .port raises on a port that is not a number
    except ValueError as exc:
        raise ValueError(f"Ray address {address!r}: the port must be a number") from exc
    if not host:
        raise ValueError(f"Ray address {address!r}: give 'auto', HOST, HOST:PORT or ray://HOST:PORT")
    return host, port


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
