"""The Ray session of a command: one of its own on this machine, or the cluster's under ``ray job submit``."""

from __future__ import annotations

import logging
import os

from rlpomcp.progress import note


def init_ray() -> bool:
    """Start a Ray session unless one is running; returns whether this call started it.

    Without ``RAY_ADDRESS`` the session is this process's own (``address="local"``: a plain ``ray.init()``
    would join any cluster another process on the machine started, ``/tmp/ray/ray_current_cluster``, and
    then refuse ``num_cpus``), with token authentication off (no token to share) and
    ``RLPOMCP_NUM_CPUS`` CPUs (default: the machine's). With ``RAY_ADDRESS`` (e.g. under ``ray job submit``)
    it joins that cluster, whose own authentication mode applies. The reaper stops the Ray processes of a
    session started here if the driver dies without ``ray.shutdown()``.
    """
    import ray

    if ray.is_initialized():
        return False
    address = os.environ.get("RAY_ADDRESS")
    kwargs: dict[str, int] = {}
    if not address:
        os.environ.setdefault("RAY_AUTH_MODE", "disabled")
        raw = os.environ.get("RLPOMCP_NUM_CPUS")
        kwargs["num_cpus"] = int(raw) if raw else (os.cpu_count() or 1)
        note(f"starting a local Ray session ({kwargs['num_cpus']} CPUs) ...")
    ray.init(
        address=address or "local",
        include_dashboard=False,
        logging_level=logging.WARNING,
        log_to_driver=False,
        **kwargs,
    )
    from rlpomcp.experiments.reaper import start_reaper

    start_reaper()
    return True
