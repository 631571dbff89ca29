"""Connecting to Ray: an embedded local instance sized to this machine, or a cluster.

``address=None`` starts a local Ray with every CPU of the machine, no dashboard, and Ray's
start-up banner and worker output silenced (unless ``RAY_ADDRESS`` is set, as it is inside
``ray job submit``: then that cluster is used). The local Ray is *lean* (:func:`lean_ray`):
no autoscaler monitor, no log monitor when quiet, the API server and dashboard agent in
Ray's minimal mode (the modules of a ``pip install ray`` without ``[default]``: no metrics
reporter polling every process), no metrics collection and no pre-started idle worker;
``ray.init(include_dashboard=False)`` alone still starts those (docs/performance.md).
``"auto"`` or ``host:port`` (or ``ray://host:port``) connects to a running cluster; an
address that does not answer is a :class:`ClusterError` raised quickly, before anything runs.
"""

from __future__ import annotations

import contextlib
import importlib
import inspect
import logging
import os
import socket
import sys
from collections.abc import Iterator
from typing import TextIO

LEAN_SYSTEM_CONFIG = {"enable_metrics_collection": False, "enable_worker_prestart": False,
                      "prestart_worker_first_driver": False}
"""Ray settings of the lean local instance: no metrics, no idle worker started ahead."""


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


LEAN_HOOKS = ("ray._private.parameter.RayParams(no_monitor=, include_log_monitor=)",
              "ray._private.utils.get_dashboard_dependency_error")
"""The private Ray functions :func:`lean_ray` patches (both Ray 2.40-2.61)."""


def _module(name: str) -> object | None:
    try:
        return importlib.import_module(name)
    except ImportError:
        return None


def _lean_hooks() -> tuple[type | None, object | None, list[str]]:
    """Ray's ``RayParams`` class, its ``ray._private.utils`` module, and the names of
    :data:`LEAN_HOOKS` this Ray lacks (``[]`` when the lean start can be applied)."""
    missing = []
    parameter, utils = (_module("ray._private.parameter"), _module("ray._private.utils"))
    params = getattr(parameter, "RayParams", None)
    try:
        names = inspect.signature(params.__init__).parameters if params is not None else {}
    except (TypeError, ValueError):
        names = {}
    if not {"no_monitor", "include_log_monitor"} <= set(names):
        missing.append(LEAN_HOOKS[0])
    if not callable(getattr(utils, "get_dashboard_dependency_error", None)):
        missing.append(LEAN_HOOKS[1])
    return params, utils, missing


@contextlib.contextmanager
def lean_ray(quiet: bool = True, warn: TextIO | None = None) -> Iterator[None]:
    """While active, a local ``ray.init`` starts no autoscaler monitor, no log monitor (if
    ``quiet``: worker output is not shown anyway) and the dashboard processes in minimal mode.

    ``ray.init`` has no options for these, so the parameters it builds
    (``ray._private.parameter.RayParams``) get ``no_monitor`` / ``include_log_monitor``
    defaults, and Ray's check for the dashboard's optional dependencies answers "missing" as
    in a minimal install. Both are private Ray APIs (:data:`LEAN_HOOKS`): if either is not
    there (another Ray version), one warning line goes to ``warn`` (default stderr), nothing is
    patched and Ray starts as it would without this."""
    params, utils, missing = _lean_hooks()
    if missing:
        import ray

        print(f"warning: Ray {ray.__version__} lacks {' and '.join(missing)}: the local Ray "
              "starts with its default processes (autoscaler monitor, log monitor, full "
              "dashboard agent; docs/performance.md)", file=warn or sys.stderr)
        yield
        return
    original_init = params.__init__
    original_check = utils.get_dashboard_dependency_error

    def init(self, *args, **kwargs):
        kwargs.setdefault("no_monitor", True)
        if quiet:
            kwargs.setdefault("include_log_monitor", False)
        original_init(self, *args, **kwargs)

    params.__init__ = init
    utils.get_dashboard_dependency_error = lambda: ImportError("candere: lean local Ray")
    try:
        yield
    finally:
        params.__init__ = original_init
        utils.get_dashboard_dependency_error = original_check


def connect(address: str | None, temp_dir: str | None = None, quiet: bool = True,
            lean: bool = True) -> str:
    """Start or join Ray; returns a short description of where trials run."""
    import ray

    if ray.is_initialized():
        return "the Ray instance already initialised in this process"
    level = logging.ERROR if quiet else logging.WARNING
    if address is None and os.environ.get("RAY_ADDRESS"):
        address = os.environ["RAY_ADDRESS"]
    if address is None:
        # Ray runs its workers at niceness 15 (ray-project/ray#24928), so on a shared machine
        # any other busy process starves the trials: measured, two trials got 4 % of a core
        # each beside two plain processes and two test runs. The trials are this instance's
        # whole work.
        os.environ.setdefault("RAY_worker_niceness", "0")
        try:
            with lean_ray(quiet) if lean else contextlib.nullcontext():
                ray.init(num_cpus=os.cpu_count(), include_dashboard=False, logging_level=level,
                         log_to_driver=not quiet, _temp_dir=temp_dir,
                         _system_config=dict(LEAN_SYSTEM_CONFIG) if lean else None)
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
