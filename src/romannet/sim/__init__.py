"""The simulated workbench: PyBullet scene, blocks, camera and height maps, grippers and motion primitives."""

from __future__ import annotations

import os
import sys

#: The paper's three motion primitives, in the order every layer uses (action indices, networks, records).
PRIMITIVES: tuple[str, ...] = ("push", "pick", "place")


def _import_pybullet_quietly() -> None:
    """Import pybullet with file descriptors 1 and 2 sent to /dev/null: its C extension prints its build time there
    on import, past Python's streams, and the package imports it here before any module of its own does."""
    if "pybullet" in sys.modules:
        return
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            stream.flush()  # what Python wrote before goes out before the descriptors are moved
    saved: list[tuple[int, int]] = []
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in (1, 2):
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # a closed descriptor: nothing to hide there
                continue
            os.dup2(devnull, fd)
        try:
            import pybullet  # noqa: F401
        finally:
            _flush_c_streams()
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)
    finally:
        os.close(devnull)


def _flush_c_streams() -> None:
    """Flush C's stdio buffers, so that a banner printf buffered for a pipe goes to /dev/null now rather than to
    the restored descriptor at exit."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, TypeError, AttributeError):  # no C library to reach this way (Windows)
        pass


_import_pybullet_quietly()
