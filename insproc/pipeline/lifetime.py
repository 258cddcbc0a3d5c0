"""Child processes that do not outlive their parent.

A worker process of a batch (insproc.pipeline.batch) calls :func:`die_with_parent` first: on
Linux the kernel sends it SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``, through
ctypes), and everywhere a watchdog thread ends it when its parent process changes (the parent
died and the process was adopted).  So a batch that is killed, even with SIGKILL, leaves no
worker behind that would go on writing its logs.

Only the standard library is imported, so that a worker can call it before NumPy loads.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

__all__ = ["die_with_parent"]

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
