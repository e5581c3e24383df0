"""Clients that come and go must not leave memory behind in the node.

Each client here is short-lived: a fresh rclpy node, either in a DDS participant of its own
(a fresh context, as a `ros2 param set` is) or in the harness's participant, which stays;
it sends one SetParameters with a 1 MB string, which the node refuses, gets its answer and
is destroyed. RustDDS kept every departed client's request in the request topic's cache
until 64 newer samples pushed it out, and the SEDP samples, SEDP records and topic data of
its endpoints (vendor/rustdds/patches/0007), so the node grew by about 1.7 MiB per client.
The node's resident size after 20 clients and after 60 must differ by less than 2 MiB.

Allocator: the node asks glibc to map 256 KiB and larger blocks for themselves
(src/cli/node.rs), so a freed 1 MB buffer goes back to the system at once; small blocks
stay in glibc's heaps for reuse, which the first clients warm up. The comparison is
therefore between 20 clients and 60, never against the idle node, and each reading is the
lowest of a few taken once the last client's departure has been discovered and processed
(SETTLE), so a request in flight does not count.
"""

import os
import time

import pytest

import legdh_harness as lh

SIZE = 1 << 20
FIRST, SECOND = 20, 60
LIMIT_MIB = 2.0
SETTLE = 4.0


def settled_rss_mib(node):
    """The node's resident size once the departures are processed: the lowest of five
    readings 0.25 s apart, after SETTLE s."""
    time.sleep(SETTLE)
    readings = []
    for _ in range(5):
        assert node.running(), f"the node exited\n{node.logs()}"
        readings.append(lh.status_kib(node.pid, "VmRSS")[0] / 1024.0)
        time.sleep(0.25)
    return min(readings)


def one_client(harness, index, own_participant):
    """A fresh node (own_participant: in a fresh context, i.e. a DDS participant of its
    own; else in the harness's) sends a refused SetParameters with a SIZE-byte string,
    then is destroyed."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    if own_participant:
        ctx = Context()
        rclpy.init(context=ctx, domain_id=harness.domain_id)
    else:
        ctx = harness.ctx
    node = rclpy.create_node(f"memory_client_{os.getpid()}_{index}", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    try:
        executor.add_node(node)
        client = AsyncParameterClient(node, lh.NODE_NAME)
        assert client.wait_for_services(timeout_sec=10.0), f"client {index}: no parameter services"
        future = client.set_parameters([Parameter("procedure", value="x" * SIZE)])
        executor.spin_until_future_complete(future, timeout_sec=10.0)
        assert future.done(), f"client {index}: no answer within 10 s"
        assert not future.result().results[0].successful, "a 1 MB procedure name was accepted"
    finally:
        executor.shutdown(timeout_sec=2)
        node.destroy_node()
        if own_participant:
            rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize("own_participant", [True, False], ids=["participant", "node"])
def test_departed_clients_leave_no_memory_behind(harness, node_factory, own_participant):
    node = node_factory()
    node.wait_up()
    for i in range(FIRST):
        one_client(harness, i, own_participant)
    first = settled_rss_mib(node)
    for i in range(FIRST, SECOND):
        one_client(harness, i, own_participant)
    second = settled_rss_mib(node)
    grown = second - first
    print(f"\nnode RSS after {FIRST} clients {first:.1f} MiB, after {SECOND} {second:.1f} MiB: "
          f"{grown:+.2f} MiB")
    assert grown < LIMIT_MIB, (
        f"the node grew by {grown:.1f} MiB over {SECOND - FIRST} departed clients "
        f"({first:.1f} -> {second:.1f} MiB), each with a refused {SIZE}-byte SetParameters")
