"""Ray, the optional extra behind ``--workers`` and ``--actors``: importing it with a helpful error, refusing an
address nothing answers at or a cluster whose token authentication turns this machine away, starting (or joining)
a cluster for the length of a block, and mapping work over a set of actors in order.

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

#: How to give this machine the cluster's token, under Ray's token authentication (RAY_AUTH_MODE=token, the
#: default from Ray 2.61): Ray reads RAY_AUTH_TOKEN first, then the file RAY_AUTH_TOKEN_PATH names, then
#: ~/.ray/auth_token. Ray's own advice leaves out RAY_AUTH_TOKEN, the one way that needs no file.
TOKEN_HELP = ("give this machine the cluster's token (`ray get-auth-token` on the head node): "
              "export RAY_AUTH_TOKEN=<token>, or write it to ~/.ray/auth_token or to a file RAY_AUTH_TOKEN_PATH "
              "names (or set RAY_AUTH_MODE=disabled here if the cluster runs without authentication)")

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


def check_token(address: str) -> None:
    """Refuse, in one line and before any work, joining the cluster at ``address`` under Ray's token
    authentication with no token on this machine (a token the cluster does not accept is refused at ``ray.init``,
    see :func:`ray_session`)."""
    try:
        from ray._raylet import AuthenticationMode, AuthenticationTokenLoader, get_authentication_mode
        from ray.exceptions import AuthenticationError
    except ImportError:  # a Ray older than token authentication (2.52): no token to look for
        return
    if get_authentication_mode() != AuthenticationMode.TOKEN:
        return
    loader = AuthenticationTokenLoader.instance()
    # Ray caches the token it loads: the sources are read as they are now, and left for ray.init to read again.
    loader.reset_cache()
    try:
        found = loader.has_token()
    except AuthenticationError as exc:  # no token, or a source that cannot be read (a missing RAY_AUTH_TOKEN_PATH)
        found, reason = False, _reason(exc)
    else:
        reason = "Ray's token authentication is on and this machine has no token"
    finally:
        loader.reset_cache()
    if not found:
        raise RomannetError(f"cannot join the Ray cluster at {address}: {reason}; {TOKEN_HELP}")


def check_ray(count: int, address: str | None, flag: str = "--workers") -> None:
    """Fail early, before any work: Ray must be installed and ``address`` (if given) must answer, with a token
    on this machine if Ray's token authentication is on."""
    require_ray(count, flag)
    if address is not None:
        check_reachable(address)
        check_token(address)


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
        # Ray before 2.52 has no AuthenticationError; ``except ()`` then catches nothing.
        refused = getattr(ray.exceptions, "AuthenticationError", ())
        try:
            ray.init(address=address, num_cpus=None if address else cpus, include_dashboard=False,
                     log_to_driver=False, configure_logging=False)
        except refused as exc:
            cluster = f"the Ray cluster at {address}" if address else "the local Ray cluster"
            raise RomannetError(f"{cluster} refused the connection: {_reason(exc)}; {TOKEN_HELP}") from None
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()


def _reason(exc: Exception) -> str:
    """The first sentence of Ray's authentication error, on one line (the rest is Ray's advice, which
    :data:`TOKEN_HELP` gives with RAY_AUTH_TOKEN too)."""
    reason = str(getattr(exc, "message", exc)).split(". ")[0]
    return " ".join(reason.split()).rstrip(".")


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
