"""Run ``rlpomcp experiment`` as the driver of a three-node Ray cluster on this machine and print, as JSON,
which nodes the trial and its env runner ran on.

``python -m tests.cluster.multinode_driver CONFIG TEMP_DIR PORT -- EXPERIMENT ARGS...``: a head (no
``worker_node`` resource) and two worker nodes with ``worker_node: 1`` (``ray.cluster_utils.Cluster``, all
with ``TEMP_DIR``), then ``rlpomcp experiment`` connected through ``RAY_ADDRESS`` as a job driver is. Its own
process so that the test run's shared local Ray session is untouched; the cluster ends with it.
"""

from __future__ import annotations

import json
import os
import sys


def main(argv: list[str]) -> int:
    """Start the cluster, run the experiment, report placements."""
    import ray
    from ray.cluster_utils import Cluster

    temp_dir, port = argv[0], int(argv[1])
    cli_args = argv[argv.index("--") + 1 :]
    cluster = Cluster(
        initialize_head=True,
        head_node_args={
            "num_cpus": 1,
            "gcs_server_port": port,
            "temp_dir": temp_dir,
            "include_dashboard": False,
        },
    )
    try:
        for _ in range(2):
            cluster.add_node(num_cpus=1, resources={"worker_node": 1}, temp_dir=temp_dir)
        cluster.wait_for_nodes()
        os.environ["RAY_ADDRESS"] = cluster.address
        from rlpomcp.cli import main as rlpomcp_main

        code = rlpomcp_main(cli_args)
        ray.init(address=cluster.address, log_to_driver=False)
        # GCS's actor table (dead actors included); ray.util.state would need the dashboard.
        actors = ray._private.state.actors().values()
        placements = [
            {"class": a["ActorClassName"], "node": a["Address"]["NodeID"]}
            for a in actors
            if "PPO" in a["ActorClassName"] or "EnvRunner" in a["ActorClassName"]
        ]
        nodes = {n["NodeID"]: n["Resources"] for n in ray.nodes()}
        report = {
            "exit_code": code,
            "head": cluster.head_node.node_id,
            "workers": [n.node_id for n in cluster.worker_nodes],
            "head_resources": nodes[cluster.head_node.node_id],
            "placements": placements,
        }
        ray.shutdown()
    finally:
        cluster.shutdown()
    print("MULTINODE " + json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
