"""Starting or joining Ray for ``capturelab train --actors K`` and ``capturelab sweep``.

* No ``--ray``: a fresh local instance with this machine's CPUs, kept on 127.0.0.1. Ray
  otherwise binds to the address that reaches the outside; setting
  ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` before Ray starts keeps every process on loopback,
  and ``address="local"`` never attaches to a stale cluster named in Ray's temp folder.
* ``--ray auto`` or ``--ray HOST:PORT``: join an existing cluster (``ray start --head`` on one
  node, ``ray start --address=HOST:PORT`` on the others); Ray's own address choice stands.
  An address is probed first, so that a wrong one fails at once instead of Ray's minutes of
  retries.

Ray is an optional dependency (the ``ray`` extra); :func:`require_ray` says how to get it.
"""

from __future__ import annotations

import os
import socket
import sys

INSTALL_HINT = "Ray is not installed; install it with: .venv/bin/pip install -e '.[ray]'  (make setup does this)"
LOOPBACK_VARIABLE = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
PROBE_TIMEOUT_S = 5.0
"""How long the reachability probe of ``--ray HOST:PORT`` waits [s]."""


class RayUnavailable(ValueError):
    """Ray is missing or the cluster cannot be reached (the message says which and how to fix it)."""


def keep_on_loopback() -> None:
    """Make the Ray processes started from now on bind to 127.0.0.1.

    Ray reads :data:`LOOPBACK_VARIABLE` when it is imported: the environment carries it to the
    processes Ray starts, and a process that imported Ray already gets it on Ray's constant."""
    os.environ[LOOPBACK_VARIABLE] = "0"
    constants = sys.modules.get("ray._private.ray_constants")
    if constants is not None:
        constants.ENABLE_RAY_CLUSTER = False


def require_ray():
    """The ``ray`` module, or :class:`RayUnavailable` with :data:`INSTALL_HINT`."""
    try:
        import ray
    except ImportError:
        raise RayUnavailable(INSTALL_HINT) from None
    return ray


def probe(address: str) -> None:
    """Raise :class:`RayUnavailable` naming ``address`` unless something listens there.

    ``auto`` is left to Ray (it reads ``RAY_ADDRESS`` or the running local cluster)."""
    if address == "auto":
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise RayUnavailable(f"--ray {address!r} is neither 'auto' nor HOST:PORT")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=PROBE_TIMEOUT_S):
            pass
    except OSError as exc:
        raise RayUnavailable(f"no Ray cluster answers at --ray {address!r}: {exc.strerror or exc}") from None


def connect(address: str | None, num_cpus: int):
    """Start a local Ray with ``num_cpus`` CPUs (``address`` None) or join ``address``; a Ray
    already started in this process is used as it is.

    Returns ``(ray module, started)``, ``started`` telling whether this call started or joined
    Ray (and so should shut it down); raises :class:`RayUnavailable` with a one-line reason."""
    if address is None:
        keep_on_loopback()
    ray = require_ray()
    if ray.is_initialized():
        return ray, False
    if address is None:
        ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, logging_level="WARNING")
        return ray, True
    probe(address)
    try:
        ray.init(address=address, logging_level="WARNING")
    except ConnectionError as exc:
        raise RayUnavailable(f"cannot join the Ray cluster at --ray {address!r}: {exc}") from None
    return ray, True


def cluster_cpus(ray) -> float:
    """CPUs the connected cluster offers in all."""
    return float(ray.cluster_resources().get("CPU", 0.0))
