"""Ray, the optional extra behind ``--workers`` and ``--actors``: importing it with a helpful error, refusing an
address nothing answers at, starting (or joining) a cluster for the length of a block, and mapping work over a
set of actors in order.

Install it with ``pip install 'romannet[ray]'``.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar

from romannet.errors import RomannetError

_CONNECT_TIMEOUT_S = 5.0
#: ``ordered_map`` hands out at most this many items per actor ahead of the next result it yields, so that an
#: actor that finished early keeps working while an earlier item is still running.
_AHEAD_PER_ACTOR = 2

Item = TypeVar("Item")


def require_ray(count: int, flag: str = "--workers") -> Any:
    """The ray module, or a one-line error saying that ``flag count`` needs it and how to install it."""
    try:
        import ray
    except ImportError:
        raise RomannetError(f"{flag} {count} needs Ray: pip install 'romannet[ray]'") from None
    return ray


def check_reachable(address: str) -> None:
    """Refuse, in one line and at once, a Ray address (host:port) that nothing answers at."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise RomannetError(f"Ray address '{address}' is not of the form host:port")
    try:
        socket.create_connection((host, int(port)), timeout=_CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise RomannetError(f"cannot reach the Ray cluster at {address}: {exc}") from None


def check_ray(count: int, address: str | None, flag: str = "--workers") -> None:
    """Fail early, before any work: Ray must be installed and ``address`` (if given) must answer."""
    require_ray(count, flag)
    if address is not None:
        check_reachable(address)


@contextmanager
def ray_session(cpus: int, address: str | None = None, flag: str = "--workers") -> Iterator[Any]:
    """Yield the ray module with a cluster to use: the caller's if Ray is already initialised (left running),
    else the one at ``address``, else a local one of ``cpus`` CPUs; one started or joined here is left at the end.
    """
    check_ray(cpus, address, flag)
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report over the network
        ray.init(address=address, num_cpus=None if address else cpus, include_dashboard=False,
                 log_to_driver=False, configure_logging=False)
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()


def ordered_map(actors: Sequence[Any], call: Callable[[Any, Item], Any], items: Iterable[Item]) -> Iterator[Any]:
    """The results of ``call(actor, item)`` (which returns a Ray object ref) for each item, in the items' order.

    Each actor runs one item at a time, the next free actor taking the next item, and items are drawn lazily (at
    most ``2 * len(actors)`` ahead of the result last yielded), so ``items`` may be endless: a caller that stops
    early leaves at most ``len(actors)`` calls running, whose results are dropped.
    """
    import ray

    pending = iter(items)
    idle = list(actors)
    running: dict[Any, tuple[int, Any]] = {}  # object ref -> (the item's position, its actor)
    finished: dict[int, Any] = {}  # position -> result, waiting for the results before it
    submitted = yielded = 0
    exhausted = False
    while True:
        while idle and not exhausted and submitted - yielded < _AHEAD_PER_ACTOR * len(actors):
            try:
                item = next(pending)
            except StopIteration:
                exhausted = True
                break
            actor = idle.pop()
            running[call(actor, item)] = (submitted, actor)
            submitted += 1
        if yielded in finished:
            yield finished.pop(yielded)
            yielded += 1
        elif running:
            [ref], _ = ray.wait(list(running), num_returns=1)
            position, actor = running.pop(ref)
            finished[position] = ray.get(ref)
            idle.append(actor)
        else:
            return
