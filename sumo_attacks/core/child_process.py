"""What a child process (a run's own process, a campaign worker) takes from the process that started it.

- Its environment as the parent's is now (`adopt_environment`): a child the forkserver starts has
  the forkserver's, copied when the forkserver started (at the first worker or isolated run of the
  process), so a variable a script set since, which a `.sumocfg` names as `${NAME}` and SUMO
  reads, was missing.
- Its end when the parent is gone, killed with SIGKILL (`exit_with_parent`): a thread polls it.
"""

from __future__ import annotations

import os
import threading
import time

#: [s] how often a child checks that the process that started it is still alive
PARENT_POLL_S = 1.0


def adopt_environment(environ: dict | None) -> None:
    """Make this process's environment `environ` (the parent's `dict(os.environ)`); None: keep it."""
    if environ is not None:
        os.environ.clear()
        os.environ.update(environ)


def exit_with_parent(parent_pid: int, exit_code: int) -> None:
    """End this process with `exit_code` once `parent_pid` is gone (or the pid now belongs to another user)."""

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            try:
                os.kill(parent_pid, 0)
            except (ProcessLookupError, PermissionError):
                os._exit(exit_code)

    threading.Thread(target=watch, name="sumo-attacks-parent-watch", daemon=True).start()
