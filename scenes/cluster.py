"""Ray for the commands that scale out (`--ray [ADDRESS]`): joining a cluster or starting a local
one, and running jobs on its tasks or actors with the results coming back to this process.

Ray is an optional extra (`pip install -e ".[cluster]"`). A missing installation and an address
where no cluster answers are refused before anything starts, naming the fix (docs/cluster.md).
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

INSTALL = 'pip install -e ".[cluster]"'
LOCAL = "local"  # `--ray` with no address: a cluster of this machine, started and stopped here
# What every worker needs before MuJoCo or numpy load: offscreen rendering, one BLAS thread.
WORKER_ENV = {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "OPENBLAS_NUM_THREADS": "1"}
RETRIES = 3  # a job whose worker died is run again this many times before the run fails
CONNECT_TIMEOUT_S = 5.0


class ClusterError(RuntimeError):
    """Ray is not installed, or no cluster answers at the address given."""


def add_arguments(parser, what: str, units: str) -> None:
    """`--workers N` and `--ray [ADDRESS]` for a command that runs `what` (e.g. "the episodes")
    in `units` (e.g. "actors") on Ray."""
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help=f"local processes, or Ray {units} at a time with --ray (default: one a core, or a "
        "cluster CPU)",
    )
    parser.add_argument(
        "--ray",
        nargs="?",
        const=LOCAL,
        metavar="ADDRESS",
        help=f"run {what} on Ray: alone, a local cluster; auto, HOST:PORT or ray://HOST:PORT "
        f"joins one (needs {INSTALL})",
    )


def check_arguments(parser, workers: int | None, ray: str | None) -> None:
    """Refuse, through the parser, a --workers under 1 and a --ray that cannot be used."""
    if workers is not None and workers < 1:
        parser.error(f"--workers must be at least 1, got {workers}")
    if ray is not None:
        try:
            check(ray)
        except ClusterError as e:
            parser.error(str(e))


def require_ray():
    """The `ray` module, or a ClusterError with the install line."""
    try:
        import ray
    except ImportError as e:
        raise ClusterError(f"--ray needs the ray package, an optional extra: {INSTALL}") from e
    return ray


def _host_port(address: str) -> tuple[str, int] | None:
    """(host, port) of "host:port" or "ray://host:port"; None for "auto"."""
    if address == "auto":
        return None
    rest = address.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ClusterError(
            f"--ray {address!r} is not a cluster address: give auto, HOST:PORT (the head's "
            "`ray start --head` port, 6379 by default) or ray://HOST:PORT (Ray Client, 10001)"
        )
    return host, int(port)


def _auto_address() -> str | None:
    """The address `auto` stands for (RAY_ADDRESS, or the cluster this machine started last),
    as Ray finds it; None where this Ray version cannot say."""
    try:
        from ray._private.services import canonicalize_bootstrap_address
    except ImportError:
        return None
    try:
        return canonicalize_bootstrap_address("auto")
    except ConnectionError:
        raise ClusterError(
            "--ray auto found no Ray cluster that this machine belongs to: start one with "
            "`ray start --head` (or join one with `ray start --address HEAD:6379`), give its "
            "address, or leave the address out (`--ray` alone) to start a local cluster"
        ) from None


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Refuse an address where nothing listens (Ray itself would retry for a minute)."""
    if address == "auto":
        address = _auto_address() or "auto"
    hp = _host_port(address)
    if hp is None:
        return
    try:
        socket.create_connection(hp, timeout=timeout).close()
    except OSError as e:
        raise ClusterError(
            f"no Ray cluster answers at {address} ({e.strerror or e}): start its head there "
            "with `ray start --head`, check the host and port, or leave the address out "
            "(`--ray` alone) to start a local cluster"
        ) from None


def check(address: str) -> None:
    """What a command checks before it starts: Ray installed, and a cluster at `address`."""
    require_ray()
    if address != LOCAL:
        check_reachable(address)


@dataclass(frozen=True)
class Cluster:
    """The connected cluster: its address and how many CPUs it offers."""

    address: str
    cpus: int


@contextmanager
def connect(address: str = LOCAL, cpus: int | None = None) -> Iterator[Cluster]:
    """Joined to the cluster at `address` ("auto", "HOST:PORT", "ray://HOST:PORT"), or to a new
    local one of `cpus` CPUs (default: every core) for `LOCAL`; disconnected (and a local one
    stopped) on leaving."""
    ray = require_ray()
    runtime_env = {"env_vars": WORKER_ENV}
    if address == LOCAL:
        ray.init(num_cpus=cpus, include_dashboard=False, runtime_env=runtime_env)
    else:
        check_reachable(address)
        try:
            ray.init(address=address, runtime_env=runtime_env)
        except ConnectionError as e:
            raise ClusterError(
                f"could not join a Ray cluster at {address}: {e}. Start one with "
                "`ray start --head`, or leave the address out to start a local cluster"
            ) from None
    try:
        yield Cluster(address, int(ray.cluster_resources().get("CPU", 1)))
    finally:
        ray.shutdown()


def _as_they_finish(ray, pending: dict, submit: Callable) -> Iterator:
    """Results of `pending` (object ref -> its slot) as each finishes; `submit(slot)` gives the
    freed slot its next job (or nothing)."""
    while pending:
        (ref,), _ = ray.wait(list(pending), num_returns=1)
        slot = pending.pop(ref)
        result = ray.get(ref)
        submit(slot)
        yield result


def map_tasks(fn: Callable, jobs: Iterable, workers: int) -> Iterator:
    """fn(job) for each job as Ray tasks, at most `workers` at a time, yielding the results as
    they finish; a task whose worker died is run again (Ray's task retries)."""
    ray = require_ray()
    task = ray.remote(num_cpus=1, max_retries=RETRIES)(fn)
    todo = iter(jobs)
    pending: dict = {}

    def submit(_slot) -> None:
        job = next(todo, None)
        if job is not None:
            pending[task.remote(job)] = None

    for _ in range(workers):
        submit(None)
    yield from _as_they_finish(ray, pending, submit)


def map_actors(cls: type, jobs: list, workers: int) -> Iterator:
    """cls().run(job) for each job on `workers` Ray actors, each made once and kept (with whatever
    it loaded) for the jobs that follow, yielding the results as they finish. An actor whose
    process died is restarted and its job run again (Ray's actor restarts and task retries),
    so each job's result comes back exactly once."""
    ray = require_ray()
    actor = ray.remote(num_cpus=1, max_restarts=RETRIES, max_task_retries=RETRIES)(cls)
    todo = iter(jobs)
    pending: dict = {}

    def submit(worker) -> None:
        job = next(todo, None)
        if job is not None:
            pending[worker.run.remote(job)] = worker

    for _ in range(min(workers, len(jobs))):
        submit(actor.remote())
    yield from _as_they_finish(ray, pending, submit)
