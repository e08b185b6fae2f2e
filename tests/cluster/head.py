"""A Ray head of the test's own: ``ray start --head`` on loopback with its own ports, temp dir and HOME
(so its auth token is its own), and a stop that ends only that head's processes (``ray stop`` would end
every Ray session of this user on the machine)."""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import psutil

#: Ports of one head, as offsets from its base port (workers take base+20 .. base+59).
_PORT_FLAGS = {
    "--port": 0,
    "--dashboard-port": 1,
    "--ray-client-server-port": 2,
    "--node-manager-port": 3,
    "--object-manager-port": 4,
    "--dashboard-agent-listen-port": 5,
    "--dashboard-agent-grpc-port": 6,
    "--runtime-env-agent-port": 7,
    "--metrics-export-port": 8,
    "--min-worker-port": 20,
    "--max-worker-port": 59,
}


class Head(NamedTuple):
    """A running head: its dashboard (job API) address, the environment a user's shell would have
    (``HOME`` holding the token, ``PATH`` with this venv's ``ray``/``python``), and its temp dir."""

    address: str
    env: dict[str, str]
    temp_dir: Path


def free_base_port(span: int = 60) -> int:
    """A base port with ``span`` free ports above it."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1]
        if base + span < 65000 and all(_free(base + i) for i in range(span)):
            return base
    raise RuntimeError("no free block of ports")


def _free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def shell_env(home: Path, **extra: str) -> dict[str, str]:
    """The environment of the README's shell: this venv's binaries first on PATH, HOME = ``home``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    env["HOME"] = str(home)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("PYTHONPATH", None)
    return env | extra


def start_head(home: Path, num_cpus: int = 2, resources: str | None = None) -> Head:
    """``ray get-auth-token --generate`` then ``ray start --head`` on 127.0.0.1, as the README says."""
    temp_dir = Path(tempfile.mkdtemp(prefix="rlp-ray-", dir="/tmp"))  # short: Ray's socket paths
    env = shell_env(home)
    subprocess.run(["ray", "get-auth-token", "--generate"], env=env, check=True, capture_output=True)
    base = free_base_port()
    cmd = ["ray", "start", "--head", "--node-ip-address", "127.0.0.1", "--dashboard-host", "127.0.0.1"]
    for flag, offset in _PORT_FLAGS.items():
        cmd += [flag, str(base + offset)]
    cmd += ["--temp-dir", str(temp_dir), "--num-cpus", str(num_cpus), "--disable-usage-stats"]
    if resources:
        cmd += ["--resources", resources]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=180)
    head = Head(f"http://127.0.0.1:{base + 1}", env, temp_dir)
    if out.returncode != 0:
        stop_head(head)
        raise RuntimeError(f"ray start failed:\n{out.stdout}\n{out.stderr}")
    head.env["RLP_RAY_START_LOG"] = out.stdout + out.stderr
    return head


def head_processes(temp_dir: Path) -> set[psutil.Process]:
    """Every process of the head whose temp dir is ``temp_dir`` (found by it in their command line), with
    their children (workers, agents)."""
    me = {os.getpid(), *(p.pid for p in psutil.Process().parents())}
    found: set[psutil.Process] = set()
    for p in psutil.process_iter(["cmdline"]):
        try:
            if p.pid not in me and any(str(temp_dir) in a for a in p.info["cmdline"] or ()):
                found.add(p)
                found.update(p.children(recursive=True))
        except psutil.Error:
            continue
    return found


def stop_head(head: Head, timeout: float = 20) -> None:
    """SIGTERM that head's processes, SIGKILL those left after ``timeout`` s."""
    procs = head_processes(head.temp_dir)
    for p in procs:
        with contextlib.suppress(psutil.Error):
            p.terminate()
    _, alive = psutil.wait_procs(list(procs), timeout=timeout)
    for p in alive:
        with contextlib.suppress(psutil.Error):
            p.kill()
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(_alive(p) for p in alive):
        time.sleep(0.2)
    shutil.rmtree(head.temp_dir, ignore_errors=True)


def _alive(p: psutil.Process) -> bool:
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False
