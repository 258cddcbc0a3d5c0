"""Process lifetime: child processes that do not outlive their parent, signals held back.

A worker process of a batch (insproc.pipeline.batch) calls :func:`die_with_parent` first: on
Linux the kernel sends it SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``, through
ctypes), and everywhere a watchdog thread ends it when its parent process changes (the parent
died and the process was adopted).  So a batch that is killed, even with SIGKILL, leaves no
worker behind that would go on writing its logs.

:func:`deferred_signals` holds SIGINT and SIGTERM back over a block that must not be cut
(the swap of an output folder, the tidying of a batch after an interrupt).

Only the standard library is imported, so that a worker can call it before NumPy loads.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

__all__ = ["die_with_parent", "deferred_signals"]

#: prctl option: the signal sent to this process when its parent thread exits.
PR_SET_PDEATHSIG = 1
#: Seconds between two looks of the watchdog at the parent's pid.
WATCH_INTERVAL_S = 0.5


def _pdeathsig(sig: int) -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch(parent: int) -> None:
    event = threading.Event()
    while not event.wait(WATCH_INTERVAL_S):
        if os.getppid() != parent:
            os._exit(1)


def die_with_parent(parent: int | None = None) -> None:
    """End this process when its parent (``parent``, default: the current one) dies.

    Parameters
    ----------
    parent : int, optional
        The pid the process must keep as its parent; when it is already gone the process
        exits at once.
    """
    parent = os.getppid() if parent is None else parent
    _pdeathsig(signal.SIGKILL)
    if os.getppid() != parent:      # the parent died before the kernel knew to tell us
        os._exit(1)
    threading.Thread(target=_watch, args=(parent,), name="insproc-parent-watch",
                     daemon=True).start()


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """SIGINT and SIGTERM held back for the block, then handled as they would have been.

    Only the main thread can change handlers; elsewhere the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    wanted = [s for s in (signal.SIGINT, signal.SIGTERM)]
    old = {}
    try:
        for sig in wanted:
            old[sig] = signal.signal(sig, lambda signum, _frame: pending.append(signum))
    except ValueError:          # not the main interpreter
        for sig, handler in old.items():
            signal.signal(sig, handler)
        yield
        return
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(pending):
            signal.raise_signal(sig)
