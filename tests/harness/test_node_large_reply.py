"""Service replies over 64 KB: sent as DATA_FRAG, they reach an rclpy (Fast DDS) client,
and that client's, and every other client's, later requests are answered.

A reply is this large legitimately when a DescribeParameters request names many
parameters: every parameter's descriptor, four times over, is about 100 KB; 64 times,
about 1.6 MB. RustDDS 0.15.1 wrote a DATA_FRAG's inline QoS (the related sample identity
every service reply carries) with a stray byte in front, so Fast DDS dropped every
fragment of any reply that needed fragmenting (one over about 65.4 KB on loopback), and
since a reliable reader delivers in order, no later reply of that server reached any client
matched at the time. With that fixed, a sample whose fragments mostly overflowed the
reader's socket buffer was still repaired at 8 fragments (2 KB) per NACK_FRAG round: the
1.6 MB reply took seconds. vendor/rustdds/patches/0006-datafrag-inline-qos-and-frag-repair.patch.
"""

import pytest

import legdh_harness as lh


def reply_bytes(response):
    from rclpy.serialization import serialize_message

    return len(serialize_message(response))


@pytest.mark.parametrize("copies, within", [(4, 1.0), (64, 2.0)], ids=["100KB", "1.6MB"])
def test_a_large_reply_arrives_and_later_replies_too(harness, client, copies, within):
    """DescribeParameters of every parameter `copies` times is answered in full within
    `within` s (0.005 s and 0.25 s here); then the same client, and a second client that
    was matched while the large reply went out, are answered again."""
    from rclpy.parameter_client import AsyncParameterClient

    other = AsyncParameterClient(harness.add_node("legdh_other_client"), lh.NODE_NAME)
    assert other.wait_for_services(timeout_sec=10.0), "second parameter client found no services"
    names = sorted(lh.call(client.list_parameters([], 0)).result.names)
    # Both clients' reply readers have matched the node's writers (one small call each).
    assert len(lh.call(other.describe_parameters(names[:1])).descriptors) == 1

    t0 = lh.time.monotonic()
    future = client.describe_parameters(names * copies)
    assert lh.wait_until(future.done, within), \
        f"no DescribeParameters reply of {len(names) * copies} descriptors within {within} s"
    took = lh.time.monotonic() - t0
    descs = future.result().descriptors
    assert [d.name for d in descs] == names * copies
    size = reply_bytes(future.result())
    assert size > (copies * 25_000), size
    print(f"{copies} x {len(names)} descriptors, {size} bytes: answered in {took * 1e3:.0f} ms")

    # The next requests, from the same client and from the other one.
    assert lh.call(client.get_parameters(["max_foot_step"]), timeout=2.0).values[0].double_value == 0.020
    assert [d.name for d in lh.call(client.describe_parameters(names), timeout=2.0).descriptors] == names
    assert [d.name for d in lh.call(other.describe_parameters(names), timeout=2.0).descriptors] == names


def test_large_replies_back_to_back(client):
    """Three 400 KB replies in a row, then a small one, all answered, in order."""
    names = sorted(lh.call(client.list_parameters([], 0)).result.names)
    futures = [client.describe_parameters(names * 16) for _ in range(3)]
    futures.append(client.describe_parameters(names[:2]))
    assert lh.wait_until(lambda: all(f.done() for f in futures), 3.0), \
        f"answered: {[f.done() for f in futures]}"
    assert [len(f.result().descriptors) for f in futures] == [len(names) * 16] * 3 + [2]
