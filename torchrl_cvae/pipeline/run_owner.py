"""Which process runs a run folder: the host and pid that its ``status.json`` names.

Two processes in one folder would interleave their CSV rows and overwrite each other's
checkpoints, and ``resume=auto`` clears a folder that has no checkpoint yet. A second start of a
sweep whose first is still going (a relaunch to pick up failed cells, say) would do both, so a run
that another live process on this host is running is refused. On another host the pid cannot be
checked; the folder is then taken as free (a cluster's requeued job starts after the old one
ended).
"""

from __future__ import annotations

import os
import socket
from typing import Any

__all__ = ["live_owner", "process_alive"]


def process_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this host (someone else's counts)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def live_owner(status: dict[str, Any] | None) -> int | None:
    """The pid of another live process of this host that ``status`` (a run's ``status.json``)
    says is running the run; ``None`` if it is not running, ran on another host, ran in this
    process, or its process is gone.

    Example:
        >>> import os, socket
        >>> here = dict(state="running", host=socket.gethostname())
        >>> live_owner({**here, "pid": os.getpid()}) is None  # this process: not another one
        True
        >>> live_owner({**here, "pid": os.getppid()}) == os.getppid()
        True
        >>> live_owner({**here, "state": "failed", "pid": os.getppid()}) is None
        True
    """
    if not status or status.get("state") != "running":
        return None
    if status.get("host") != socket.gethostname():
        return None
    pid = int(status.get("pid", -1))
    if pid == os.getpid() or not process_alive(pid):
        return None
    return pid
