"""A Ray cluster of two nodes simulated on this machine (``ray.cluster_utils.Cluster``), kept on
127.0.0.1, for the distributed-training tests and ``bench/distributed_scaling.py``."""

from __future__ import annotations

import contextlib

from policies.training.raycluster import keep_on_loopback


@contextlib.contextmanager
def two_node_cluster(cpus_per_node: int = 1):
    """Yield the address (HOST:PORT) of a started head node plus one worker node, each with
    ``cpus_per_node`` CPUs; no driver is connected. Shut down on exit."""
    keep_on_loopback()  # before Ray starts: every node on 127.0.0.1
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": cpus_per_node, "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=cpus_per_node)
        yield cluster.address
    finally:
        cluster.shutdown()
