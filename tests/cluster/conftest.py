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


def submit_cli(head: Head, *args: str, timeout: float = 480) -> subprocess.CompletedProcess:
    """The README's command, run from the checkout:
    ``RAY_AUTH_MODE=token ray job submit --address A --runtime-env cluster/runtime_env.yaml -- ARGS``."""
    cmd = ["ray", "job", "submit", "--address", head.address, "--runtime-env", "cluster/runtime_env.yaml"]
    return subprocess.run(
        [*cmd, "--", *args],
        cwd=REPO,
        env=head.env | {"RAY_AUTH_MODE": "token"},
        capture_output=True,
        text=True,
        timeout=timeout,
    )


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
