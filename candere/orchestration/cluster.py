"""Connecting to Ray: an embedded local instance sized to this machine, or a cluster.

``address=None`` starts a local Ray with every CPU of the machine, no dashboard, and Ray's
start-up banner and worker output silenced (unless ``RAY_ADDRESS`` is set, as it is inside
``ray job submit``: then that cluster is used). ``"auto"`` or ``host:port`` (or
``ray://host:port``) connects to a running cluster; an address that does not answer is a
:class:`ClusterError` raised quickly, before anything runs.
"""

from __future__ import annotations

import logging
import os
import socket


class ClusterError(RuntimeError):
    """Ray could not be started or reached."""


def _host_port(address: str) -> tuple[str, int] | None:
    text = address.split("://", 1)[-1]
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        return None
    return host or "127.0.0.1", int(port)


def check_reachable(address: str, timeout: float = 3.0) -> None:
    """Raise :class:`ClusterError` if ``host:port`` of ``address`` refuses a TCP connection."""
    target = _host_port(address)
    if target is None:
        if address != "auto":
            raise ClusterError(f"cannot parse Ray address {address!r}; use 'auto', host:port "
                               f"or ray://host:port")
        return
    try:
        with socket.create_connection(target, timeout=timeout):
            pass
    except OSError as error:
        raise ClusterError(f"Ray cluster at {address!r} is not reachable ({error}); start it "
                           f"with `ray start --head` or `ray up cluster.yaml`, or leave "
                           f"--address out to run on this machine") from None


def connect(address: str | None, temp_dir: str | None = None, quiet: bool = True) -> str:
    """Start or join Ray; returns a short description of where trials run."""
    import ray

    if ray.is_initialized():
        return "the Ray instance already initialised in this process"
    level = logging.ERROR if quiet else logging.WARNING
    if address is None and os.environ.get("RAY_ADDRESS"):
        address = os.environ["RAY_ADDRESS"]
    if address is None:
        # Ray runs its workers at niceness 15 (ray-project/ray#24928), so on a shared machine
        # any other busy process starves the trials: measured here, two trials got 4 % of a
        # core each beside two plain processes. The trials are this instance's whole work.
        os.environ.setdefault("RAY_worker_niceness", "0")
        try:
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, logging_level=level,
                     log_to_driver=not quiet, _temp_dir=temp_dir)
        except Exception as error:  # noqa: BLE001 - any start-up failure is reported the same
            raise ClusterError(f"could not start a local Ray instance: {error}") from None
        return f"a local Ray instance with {os.cpu_count()} CPUs"
    check_reachable(address)
    try:
        ray.init(address=address, logging_level=level, log_to_driver=not quiet)
    except Exception as error:  # noqa: BLE001
        raise ClusterError(f"could not connect to the Ray cluster at {address!r}: {error}") from None
    cpus = int(ray.cluster_resources().get("CPU", 0))
    return f"the Ray cluster at {address} ({cpus} CPUs)"
