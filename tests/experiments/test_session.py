"""The Ray start of a command: retried when the node misses Ray's startup wait, and a start that fails
for good is one ``rlpomcp: error:`` line, never Ray's traceback."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _rlpomcp(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rlpomcp", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env=os.environ | {"PYTHONPATH": str(REPO)} | env,
    )


def test_a_ray_start_that_fails_for_good_is_one_error_line_after_the_retries(tmp_path):
    blocker = tmp_path / "not-a-directory"
    blocker.write_text("a file where Ray wants its temp dir")
    env = {"RAY_TMPDIR": str(blocker / "ray"), "RLPOMCP_RAY_START_ATTEMPTS": "2", "RAY_ADDRESS": ""}
    proc = _rlpomcp(["experiment", "smoke", "--root", str(tmp_path)], env, tmp_path)
    assert proc.returncode == 1, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("rlpomcp: error:")]
    assert len(errors) == 1 and "could not start a local Ray session (2 attempt(s); last: " in errors[0]
    assert "NotADirectoryError" in errors[0]
    assert "Traceback" not in proc.stderr
    assert (
        sum("Ray did not start" in line and "attempt 2 of 2" in line for line in proc.stderr.splitlines())
        == 1
    )
    assert not (tmp_path / "runs").exists()


def test_a_node_that_misses_rays_startup_wait_is_started_again(tmp_path):
    """The first ``ray.init`` raises what Ray raises when its raylet misses the 30 s registration wait; the
    second attempt starts a real session."""
    script = textwrap.dedent(
        """
        import logging, ray
        from rlpomcp.experiments import session
        real, calls = ray.init, []
        def flaky(*args, **kwargs):
            calls.append(kwargs)
            if len(calls) == 1:
                raise Exception("The current node timed out during startup. This could happen because ...")
            return real(*args, **kwargs)
        ray.init = flaky
        session.RETRY_PAUSES_S = (0.1,)
        logging.basicConfig(level=logging.WARNING)
        assert session.init_ray() is True and ray.is_initialized() and len(calls) == 2
        assert ray.cluster_resources()["CPU"] == 1
        ray.shutdown()
        print("started on attempt", len(calls))
        """
    )
    env = os.environ | {"PYTHONPATH": str(REPO), "RLPOMCP_NUM_CPUS": "1", "RAY_ADDRESS": ""}
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env
    )
    assert proc.returncode == 0, proc.stderr
    assert "started on attempt 2" in proc.stdout
    assert "Ray did not start (Exception: The current node timed out during startup" in proc.stderr


def test_a_bad_cpu_count_or_attempt_count_is_a_usage_error_before_ray_starts(tmp_path):
    for name, value in (("RLPOMCP_NUM_CPUS", "two"), ("RLPOMCP_RAY_START_ATTEMPTS", "0")):
        proc = _rlpomcp(
            ["experiment", "smoke", "--root", str(tmp_path)], {name: value, "RAY_ADDRESS": ""}, tmp_path
        )
        assert proc.returncode == 2
        assert proc.stderr.strip().splitlines() == [
            f"rlpomcp: error: {name}={value!r} must be a whole number >= 1"
        ]
