"""The Ray session of a command: one of its own on this machine, or the cluster's under ``ray job submit``.

On a busy machine a local node can miss Ray's fixed 30 s wait for its raylet to register ("The current node
timed out during startup"); the start is then retried (``RLPOMCP_RAY_START_ATTEMPTS`` attempts, default
:data:`START_ATTEMPTS`, each after the partial session is shut down), workers get longer to register
(``RAY_worker_register_timeout_seconds``, default :data:`WORKER_REGISTER_TIMEOUT_S` s unless set), and a
start that still fails is one :class:`RayStartError` line, never Ray's traceback.
"""

from __future__ import annotations

import logging
import os
import time

from rlpomcp.errors import RlpomcpError, UsageError
from rlpomcp.progress import note

logger = logging.getLogger(__name__)

#: Attempts at starting a local session (``RLPOMCP_RAY_START_ATTEMPTS`` overrides it).
START_ATTEMPTS = 3
#: Seconds to wait before the second, third ... attempt (the last value repeats).
RETRY_PAUSES_S = (2.0, 5.0)
#: Seconds a worker of a local session may take to register with its raylet (Ray's default is 60).
WORKER_REGISTER_TIMEOUT_S = 180


class RayStartError(RlpomcpError):
    """Ray could not be started (or joined): the command cannot run."""

    exit_code = 1


def _positive_int_env(name: str, default: int) -> int:
    raw = os.environ.get(name, "").strip()
    if not raw:
        return default
    try:
        value = int(raw)
    except ValueError:
        raise UsageError(f"{name}={raw!r} must be a whole number >= 1") from None
    if value < 1:
        raise UsageError(f"{name}={raw!r} must be a whole number >= 1")
    return value


def _shutdown_quietly() -> None:
    """Stop what a failed ``ray.init`` left running (its raylet, GCS), so the next attempt starts clean."""
    import ray

    try:
        ray.shutdown()
    except Exception:  # noqa: BLE001 - a half-started session may fail to stop; the next start reports
        logger.debug("ray.shutdown after a failed start failed", exc_info=True)


def init_ray() -> bool:
    """Start a Ray session unless one is running; returns whether this call started it.

    Without ``RAY_ADDRESS`` the session is this process's own (``address="local"``: a plain ``ray.init()``
    would join any cluster another process on the machine started, ``/tmp/ray/ray_current_cluster``, and
    then refuse ``num_cpus``), with token authentication off (no token to share) and
    ``RLPOMCP_NUM_CPUS`` CPUs (default: the machine's); its start is retried (module docstring). With
    ``RAY_ADDRESS`` (e.g. under ``ray job submit``) it joins that cluster, whose own authentication mode
    applies. The reaper stops the Ray processes of a session started here if the driver dies without
    ``ray.shutdown()``. Raises :class:`RayStartError` (one line) when no session could be had.
    """
    import ray

    if ray.is_initialized():
        return False
    address = os.environ.get("RAY_ADDRESS")
    kwargs: dict[str, int] = {}
    attempts = 1
    if not address:
        os.environ.setdefault("RAY_AUTH_MODE", "disabled")
        os.environ.setdefault("RAY_worker_register_timeout_seconds", str(WORKER_REGISTER_TIMEOUT_S))
        kwargs["num_cpus"] = _positive_int_env("RLPOMCP_NUM_CPUS", os.cpu_count() or 1)
        attempts = _positive_int_env("RLPOMCP_RAY_START_ATTEMPTS", START_ATTEMPTS)
        note(f"starting a local Ray session ({kwargs['num_cpus']} CPUs) ...")
    failure: Exception | None = None
    for attempt in range(1, attempts + 1):
        try:
            ray.init(
                address=address or "local",
                include_dashboard=False,
                logging_level=logging.WARNING,
                log_to_driver=False,
                **kwargs,
            )
            break
        except Exception as err:  # noqa: BLE001 - Ray raises a bare Exception for a node start timeout
            failure = err
            _shutdown_quietly()
            if attempt < attempts:
                pause = RETRY_PAUSES_S[min(attempt - 1, len(RETRY_PAUSES_S) - 1)]
                logger.warning(
                    "Ray did not start (%s); retrying in %.0f s (attempt %d of %d)",
                    _first_line(err),
                    pause,
                    attempt + 1,
                    attempts,
                )
                time.sleep(pause)
    else:
        where = f"join the Ray cluster at RAY_ADDRESS={address}" if address else "start a local Ray session"
        hint = (
            "check that the cluster is up and reachable"
            if address
            else "see Ray's logs in its temp dir (RAY_TMPDIR, default /tmp/ray); on a busy machine retry "
            "later or raise RLPOMCP_RAY_START_ATTEMPTS"
        )
        raise RayStartError(
            f"could not {where} ({attempts} attempt(s); last: {_first_line(failure)}); {hint}"
        ) from None
    from rlpomcp.experiments.reaper import start_reaper

    start_reaper()
    return True


def _first_line(err: BaseException | None) -> str:
    """``Type: first line of the message`` of ``err``."""
    if err is None:
        return "unknown error"
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__
