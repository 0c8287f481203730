"""Where the embarrassingly parallel jobs run: local processes, or Ray tasks on a cluster.

Expert generation and comparison grids are many independent, deterministic jobs whose
results only the driver writes. ``--backend ray`` turns each job (a batch of expert attempts,
one training run) into a Ray task with its CPU need declared; Ray retries a task whose worker
dies (``max_retries``), and :func:`ordered` hands the results back in submission order, so
the driver writes exactly what the local backend would. Ray is an optional extra
(``pip install '.[ray]'``); nothing here imports it unless asked to.

``--ray-address``: ``None`` starts a private local Ray instance for the command (stopped at
the end); ``auto`` joins the cluster this machine belongs to; ``ray://HOST:10001`` connects a
Ray client to a remote head node. Every node needs the project installed
(``pip install '.[ray]'``) so that tasks can import it.
"""

from __future__ import annotations

import warnings
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any, Literal, get_args

from sdrl.errors import SdrlError

BackendName = Literal["local", "ray"]
"""Where jobs run: local processes or Ray tasks."""
BACKENDS: tuple[BackendName, ...] = get_args(BackendName)
RETRIES = 3
"""Times Ray re-runs a task whose worker process died."""


def import_ray() -> Any:
    """The ``ray`` module, or a :class:`SdrlError` that says how to install it."""
    try:
        import ray
    except ImportError:
        raise SdrlError(
            "--backend ray needs Ray, an optional extra: pip install '.[ray]' "
            "(or pip install 'ray[client]>=2.40')"
        ) from None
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
                ray.init(address=address or "local", include_dashboard=False,
                         log_to_driver=False, configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = f"the Ray cluster at {address!r}" if address else "a local Ray instance"
            raise SdrlError(f"cannot start or reach {where}: {_first_line(exc)}") from None
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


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
