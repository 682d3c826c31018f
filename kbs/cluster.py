"""Evaluation episodes as tasks on a Ray cluster (``kbs eval --cluster ADDRESS``).

Each episode is one Ray task that runs a whole :class:`kbs.launcher.Launcher` (its reasoner, sim
and controller) on one node, on that node's loopback, exactly as ``--jobs`` does on this machine:
the records are the same bit for bit (lockstep from the seed), only where they ran differs.
Results come back as each task ends (the progress bar and the ``--json`` file follow them, so
``--resume`` works as without a cluster). A task whose worker or node dies is run again on
another by Ray (``max_retries``); an episode that ends badly is a record like any other, not a
retry. ``ray`` is the optional extra ``cluster`` (``uv sync --extra cluster``); this module
imports it only when called.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Callable, Sequence
from typing import Any

from kbs.launcher import RunConfig, RunResult

log = logging.getLogger("kbs.cluster")

#: CPUs one episode asks of its node: the sim steps on one core; the controller and the reasoner
#: share the other's time (each waits for the others in lockstep)
EPISODE_CPUS = 1.0
#: how often Ray runs a task again when its worker process or node is lost
MAX_RETRIES = 3
#: how long the head's port may take to accept a connection before --cluster gives up
CONNECT_TIMEOUT_S = 10.0


class ClusterError(RuntimeError):
    """Ray is missing or the cluster cannot be reached (a usage error: exit code 2)."""


def _episode(cfg: RunConfig, ep: Any) -> tuple[dict[str, Any], RunResult]:
    """One episode on a worker: its record and run, as ``kbs.evaluation`` makes them."""
    from kbs.evaluation import record_of
    from kbs.launcher import Launcher

    result = Launcher(cfg).run()
    return record_of(ep, cfg, result), result


def connect(address: str, jobs: int) -> Any:
    """``ray`` connected to ``address``; ``local`` starts a throwaway one-node cluster.

    A local cluster gets ``jobs`` CPUs, so that ``--jobs`` still bounds the episodes at a time.
    """
    try:
        import ray
    except ImportError as exc:
        raise ClusterError(
            "--cluster needs Ray: `uv sync --extra cluster` (scripts/setup.sh installs it)"
        ) from exc
    kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
    if address != "local":
        _reachable(address)  # ray.init would retry an unreachable head for minutes
    try:
        if address == "local":
            ray.init(num_cpus=max(1, jobs), **kw)
        else:
            ray.init(address=address, **kw)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise ClusterError(f"cannot reach the Ray cluster at {address}: {exc}") from exc
    return ray


def _reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """ClusterError unless a TCP connection to the head ``host:port`` opens within ``timeout``."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise ClusterError(f"--cluster wants HOST:PORT of a Ray head, or local: {address!r}")
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ClusterError(f"cannot reach the Ray cluster at {address}: {exc}") from exc


def run_on_cluster(
    episodes: Sequence[Any],
    configs: Sequence[RunConfig],
    address: str,
    jobs: int = 1,
    on_done: Callable[[dict[str, Any]], None] | None = None,
) -> list[tuple[dict[str, Any], RunResult]]:
    """Run ``configs[i]`` for ``episodes[i]`` as Ray tasks; (record, result) in plan order.

    ``on_done`` is called in this thread as each task's result arrives, in the order they end.
    """
    ray = connect(address, jobs)
    try:
        task = ray.remote(num_cpus=EPISODE_CPUS, max_retries=MAX_RETRIES)(_episode)
        refs = [task.remote(cfg, ep) for cfg, ep in zip(configs, episodes, strict=True)]
        where = {ref: i for i, ref in enumerate(refs)}
        out: list[tuple[dict[str, Any], RunResult] | None] = [None] * len(refs)
        waiting = list(refs)
        nodes = {n["NodeID"] for n in ray.nodes() if n.get("Alive")}
        log.info("%d episodes on %d node(s) at %s", len(refs), len(nodes), address)
        while waiting:
            ready, waiting = ray.wait(waiting, num_returns=1)
            for ref in ready:
                rec, result = ray.get(ref)
                out[where[ref]] = (rec, result)
                if on_done:
                    on_done(rec)
        return [x for x in out if x is not None]
    finally:
        ray.shutdown()
