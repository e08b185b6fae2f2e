"""Cluster fixtures: a Ray head of this module's own (``ray start --head`` on loopback, token auth as the
README sets it up), stopped at the end, and the README's ``ray job submit`` command."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest

from tests.cluster.head import Head, start_head, stop_head

#: The checkout the job ships (runtime_env working_dir ".").
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def head(tmp_path_factory) -> Head:
    """A head with 2 CPUs on 127.0.0.1, its own ports, temp dir and ``HOME`` (token)."""
    h = start_head(tmp_path_factory.mktemp("home"))
    try:
        yield h
    finally:
        stop_head(h)


#: What Ray's job server answers while the head's dashboard agent has not registered yet ("please try again
#: later"): seen once on a fresh head, seconds after ``ray start``.
NO_AGENT_YET = "No available agent to submit job"


def submit_cli(
    head: Head, *args: str, timeout: float = 480, agent_wait: float = 60
) -> subprocess.CompletedProcess:
    """The README's command, run from the checkout:
    ``RAY_AUTH_MODE=token ray job submit --address A --runtime-env cluster/runtime_env.yaml -- ARGS``;
    submitted again, for at most ``agent_wait`` s, only while Ray answers :data:`NO_AGENT_YET`."""
    cmd = ["ray", "job", "submit", "--address", head.address, "--runtime-env", "cluster/runtime_env.yaml"]
    deadline = time.monotonic() + agent_wait
    while True:
        out = subprocess.run(
            [*cmd, "--", *args],
            cwd=REPO,
            env=head.env | {"RAY_AUTH_MODE": "token"},
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        if out.returncode == 0 or NO_AGENT_YET not in out.stderr + out.stdout or time.monotonic() > deadline:
            return out
        time.sleep(2.0)


def job_client(head: Head):
    """A JobSubmissionClient for ``head`` carrying its token (this test process runs with auth disabled)."""
    from ray.job_submission import JobSubmissionClient

    token = (Path(head.env["HOME"]) / ".ray" / "auth_token").read_text().strip()
    return JobSubmissionClient(head.address, headers={"Authorization": f"Bearer {token}"})


def wait_job(client, job_id: str, states: set[str], timeout: float = 480) -> str:
    """Poll until the job's status is one of ``states``; returns it (AssertionError with the logs if not)."""
    deadline = time.monotonic() + timeout
    status = ""
    while time.monotonic() < deadline:
        status = str(client.get_job_status(job_id).value)
        if status in states:
            return status
        if status in {"SUCCEEDED", "FAILED", "STOPPED"}:
            break
        time.sleep(2)
    raise AssertionError(f"job {job_id} is {status}, wanted {states}:\n{client.get_job_logs(job_id)[-4000:]}")
