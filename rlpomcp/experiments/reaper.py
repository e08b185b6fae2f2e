"""Stop the Ray processes an experiment started when its driver exits, however it exits.

``ray.init()`` in the driver starts a local Ray session (GCS, raylet, agents, trial and env-runner
workers). A clean exit calls ``ray.shutdown()``; a SIGKILL (OOM killer, ``kill -9``, a lost terminal)
does not, and some of those processes (the dashboard and runtime-env agents) outlive it and ignore
SIGTERM. :func:`start_reaper` launches a tiny watcher in its own session: every ``interval`` seconds it
records the driver's descendants; once the driver is gone it sends them SIGTERM, then SIGKILL to those
still alive after a grace period. It only ever signals processes it saw as the driver's descendants (pid
and start time both checked), so nothing else on the machine is touched.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time

import psutil

logger = logging.getLogger(__name__)

#: Seconds between scans of the driver's process tree, and the grace period after SIGTERM.
INTERVAL_S = 1.0
GRACE_S = 5.0


def start_reaper(driver_pid: int | None = None) -> subprocess.Popen:
    """Start the watcher of ``driver_pid`` (this process by default); it exits after cleaning up."""
    pid = os.getpid() if driver_pid is None else int(driver_pid)
    return subprocess.Popen(
        [sys.executable, "-m", "rlpomcp.experiments.reaper", str(pid)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # not in the driver's process group: survives its Ctrl-C and kill -9
        close_fds=True,
    )


def _alive(proc: psutil.Process) -> bool:
    try:
        return proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def watch(driver_pid: int, interval: float = INTERVAL_S, grace: float = GRACE_S) -> int:
    """Record the driver's descendants until it exits, then stop them; returns how many were signalled."""
    me = os.getpid()
    try:
        driver = psutil.Process(driver_pid)
    except psutil.NoSuchProcess:
        return 0
    seen: dict[int, psutil.Process] = {}
    while _alive(driver):
        try:
            for child in driver.children(recursive=True):
                if child.pid != me:
                    seen.setdefault(child.pid, child)
        except psutil.NoSuchProcess:
            break
        time.sleep(interval)
    # psutil.Process remembers each start time: is_running() is False for a recycled pid.
    left = [p for p in seen.values() if _alive(p)]
    for proc in list(left):
        try:
            left += [c for c in proc.children(recursive=True) if c.pid != me and c.pid not in seen]
        except psutil.NoSuchProcess:
            continue
    for proc in left:
        try:
            proc.terminate()
        except psutil.NoSuchProcess:
            continue
    _, alive = psutil.wait_procs(left, timeout=grace)
    for proc in alive:
        try:
            proc.kill()
        except psutil.NoSuchProcess:
            continue
    return len(left)


if __name__ == "__main__":
    sys.exit(0 if watch(int(sys.argv[1])) >= 0 else 1)
