"""Where the embarrassingly parallel jobs run: local processes, or Ray tasks on a cluster.

Expert generation and comparison grids are many independent, deterministic jobs whose
results only the driver writes. ``--backend ray`` turns each job (a batch of expert attempts,
one training run) into a Ray task with its CPU need declared; Ray retries a task whose worker
dies (``max_retries``), and :func:`ordered` hands the results back in submission order, so
the driver writes exactly what the local backend would. Ray is an optional extra
(``pip install 'sdrl-warehouse[ray]'``); nothing here imports it unless asked to.

``--ray-address``: ``None`` starts a private local Ray instance for the command (stopped at
the end), whose servers listen on the loopback interface only (127.0.0.1: nothing on the
network can reach it); ``auto`` joins the cluster this machine belongs to;
``ray://HOST:10001`` connects a Ray client to a remote head node. Every node needs the
project installed (``pip install 'sdrl-warehouse[ray]'``) so that tasks can import it.
"""

from __future__ import annotations

import importlib
import os
import warnings
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any, Literal, get_args

from sdrl.errors import SdrlError
from warehouse.extras import missing_extra

BackendName = Literal["local", "ray"]
"""Where jobs run: local processes or Ray tasks."""
BACKENDS: tuple[BackendName, ...] = get_args(BackendName)
RETRIES = 3
"""Times Ray re-runs a task whose worker process died."""
SINGLE_MACHINE_VAR = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray's switch (``ray._private.ray_constants.ENABLE_RAY_CLUSTER``) that, when off, makes a
node take 127.0.0.1 as its address instead of the one its route out uses."""


def import_ray() -> Any:
    """The ``ray`` module, or a :class:`MissingExtraError` that says how to install it."""
    try:
        import ray
    except ModuleNotFoundError:
        raise missing_extra("ray", "--backend ray") from None
    return ray


def check_backend(backend: str, address: str | None) -> None:
    """Refuse an unknown backend, or an address without the Ray backend."""
    if backend not in BACKENDS:
        raise SdrlError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if address is not None and backend != "ray":
        raise SdrlError("--ray-address needs --backend ray")


@contextmanager
def ray_session(address: str | None) -> Iterator[Any]:
    """Ray connected to ``address`` (or a fresh local instance) for the block."""
    ray = import_ray()
    started = not ray.is_initialized()
    if started:
        try:
            with warnings.catch_warnings():  # the error below says it once
                warnings.simplefilter("ignore")
                if address is None:
                    _init_loopback(ray)
                else:
                    ray.init(address=address, include_dashboard=False, log_to_driver=False,
                             configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = f"the Ray cluster at {address!r}" if address else "a local Ray instance"
            raise SdrlError(f"cannot start or reach {where}: {_first_line(exc)}") from None
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _init_loopback(ray: Any) -> None:
    """Start a private local Ray instance listening on 127.0.0.1 only.

    Ray binds its servers to the node's address, and on Linux it takes the address of the
    route out (reachable from the network). With its cluster switch off it takes 127.0.0.1
    instead; the driver reads the switch when it starts the node and the processes it
    starts read it from the environment, so both are set for the start and put back after,
    leaving a later ``--ray-address`` session of this process as Ray would run it.
    """
    constants: Any = importlib.import_module("ray._private.ray_constants")
    saved_env, saved = os.environ.get(SINGLE_MACHINE_VAR), constants.ENABLE_RAY_CLUSTER
    os.environ[SINGLE_MACHINE_VAR] = "0"
    constants.ENABLE_RAY_CLUSTER = False
    try:
        ray.init(address="local", include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    finally:
        constants.ENABLE_RAY_CLUSTER = saved
        if saved_env is None:
            os.environ.pop(SINGLE_MACHINE_VAR, None)
        else:
            os.environ[SINGLE_MACHINE_VAR] = saved_env


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def _get(ray: Any, ref: Any) -> Any:
    """A task's result; a task that failed for good becomes one :class:`SdrlError`."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayError as exc:
        raise SdrlError(f"a Ray task failed after {RETRIES} retries or with an error: "
                        f"{_first_line(exc)}") from None


def cluster_cpus(ray: Any) -> int:
    """CPUs the cluster offers (at least 1)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def ordered(
    ray: Any,
    function: Callable[..., Any],
    jobs: Iterable[tuple[Any, ...]],
    *,
    num_cpus: float = 1,
    in_flight: int | None = None,
) -> Iterator[Any]:
    """Results of ``function(*job)`` run as Ray tasks, in job order.

    At most ``in_flight`` tasks (default: twice the cluster's CPUs) are outstanding, so a
    consumer that stops early wastes little; tasks still running then are cancelled.
    """
    remote = ray.remote(num_cpus=num_cpus, max_retries=RETRIES)(function)
    limit = in_flight or 2 * cluster_cpus(ray)
    pending: deque = deque()
    source = iter(jobs)
    try:
        for job in source:
            pending.append(remote.remote(*job))
            if len(pending) >= limit:
                yield _get(ray, pending.popleft())
        while pending:
            yield _get(ray, pending.popleft())
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
