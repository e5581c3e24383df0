"""A controller is told when the node is gone, not only that foot targets stop coming.

The /leg/foot_target writer offers LIVELINESS AUTOMATIC with the lease
`target_liveliness_lease` (default 0.5 s). An rclpy subscriber that requests it gets a
liveliness-changed event (alive_count 1 -> 0, not_alive_count_change +1) within 1 s of the
node dying, and none while the node is alive and idle for a minute. Fast DDS judges the
writer by the lease it offers; the vendored RustDDS asserts AUTOMATIC liveliness every
third of it (vendor/rustdds/patches/0003-assert-liveliness-per-lease.patch).
"""

import threading
import time

import legdh_harness as lh

LEASE = 0.5  # s: the schema's default for target_liveliness_lease
IDLE = 60.0  # s the node is watched alive and idle
NOTICE = 1.0  # s after SIGKILL by which the subscriber must have heard


class LivelinessEvents:
    """(time.monotonic(), alive_count, not_alive_count, not_alive_count_change) per event."""

    def __init__(self):
        self.items = []
        self.cond = threading.Condition()

    def __call__(self, info):
        with self.cond:
            self.items.append((time.monotonic(), info.alive_count, info.not_alive_count,
                               info.not_alive_count_change))
            self.cond.notify_all()

    def snapshot(self):
        with self.cond:
            return list(self.items)

    def wait_for(self, pred, timeout):
        return lh.wait_until(lambda: next((e for e in self.snapshot() if pred(e)), None), timeout)


def liveliness_subscriber(harness, events, incompatible):
    from geometry_msgs.msg import PoseStamped
    from rclpy.duration import Duration
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.qos import LivelinessPolicy

    q = lh.qos(10)
    q.liveliness = LivelinessPolicy.AUTOMATIC
    q.liveliness_lease_duration = Duration(seconds=LEASE)
    callbacks = SubscriptionEventCallbacks(
        liveliness=events, incompatible_qos=lambda i: incompatible.append(i.last_policy_kind))
    return harness.node.create_subscription(
        PoseStamped, lh.TOPICS["foot_target"], lambda m: None, q, event_callbacks=callbacks)


def test_a_killed_node_is_reported_lost_within_a_second_and_an_idle_one_is_not(
        harness, node_factory, params_file):
    events, incompatible = LivelinessEvents(), []
    sub = liveliness_subscriber(harness, events, incompatible)
    node = node_factory(params_file)
    node.wait_up()
    client = lh.param_client(harness)
    offered = lh.get_params(client, ["target_liveliness_lease"])[0]
    assert offered == LEASE, f"target_liveliness_lease defaults to {offered} s, not {LEASE} s"

    assert lh.wait_until(lambda: sub.get_publisher_count() > 0, 15), (
        f"the liveliness subscriber did not match the node's foot-target writer "
        f"(incompatible QoS: {incompatible})\n{node.logs()}")
    alive = events.wait_for(lambda e: e[1] == 1, 5)
    assert alive, f"the writer was never reported alive: {events.snapshot()}\n{node.logs()}"

    # Alive and idle (no commands, so no foot targets): liveliness rests on RustDDS's
    # periodic assertions alone, and must hold.
    time.sleep(IDLE)
    lost_while_alive = [e for e in events.snapshot() if e[1] == 0 or e[3] > 0]
    assert node.running() and not lost_while_alive, (
        f"the live, idle node was reported lost: {lost_while_alive}\n{node.logs()}")

    killed = time.monotonic()
    node.kill()
    lost = events.wait_for(lambda e: e[0] >= killed and e[1] == 0 and e[3] == 1, 3 * NOTICE)
    seen = [(round(t - killed, 3), a, n, dn) for t, a, n, dn in events.snapshot()]
    assert lost and lost[0] - killed <= NOTICE, (
        f"no liveliness-lost event within {NOTICE} s of SIGKILL (lease {LEASE} s); "
        f"events (s after the kill, alive, not alive, not-alive change): {seen}")
    print(f"liveliness lost {lost[0] - killed:.2f} s after SIGKILL (lease {LEASE} s)")
    assert not incompatible, f"incompatible QoS reported: {incompatible}"
