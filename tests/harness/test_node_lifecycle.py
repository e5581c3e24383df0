"""/robot_description for late joiners; start, stop (SIGINT, SIGTERM, SIGHUP, SIGUSR1: each a clean
stop) and restart under one harness."""

import signal

import pytest

import legdh_harness as lh

STOP_WITHIN = 3.0  # s from the signal to the exit


def expected_urdf(params_file, urdf_of):
    return urdf_of(params_file).read_text()


def test_late_joining_subscriber_gets_robot_description(harness, node_factory, params_file, urdf_of):
    node_factory(params_file)
    harness.handshake(outputs=("foot_target", "robot_description"))
    first = harness.col["robot_description"].wait_for(lambda m: True, 5.0)
    assert first is not None, "the harness's own transient-local reader got no /robot_description"
    lh.time.sleep(1.0)  # well after the node published it
    from std_msgs.msg import String

    late = harness.add_node("legdh_late_joiner")
    col = lh.Collector()
    late.create_subscription(String, lh.TOPICS["robot_description"], col, lh.qos(1, transient_local=True))
    msg = col.wait_for(lambda m: True, 5.0)
    assert msg is not None, "a late-joining transient-local subscriber got no /robot_description"
    want = expected_urdf(params_file, urdf_of)
    assert msg.data.strip() == want.strip(), "/robot_description differs from `leg_dh urdf` of the params"
    # Pinocchio parses what the node sent and puts the straight foot 0.825 m below the hip.
    p, _ = lh.Oracle(xml=msg.data).foot({})
    assert abs(p[2] + 0.825) < 1e-12 and abs(p[0]) < 1e-12 and abs(p[1]) < 1e-12
    assert len(col) == 1, "transient-local depth 1: one description, not a history"


def wait_unmatched(harness, timeout=5.0):
    return lh.wait_until(lambda: harness.pub["angles"].get_subscription_count() == 0
                         and harness.sub["foot_target"].get_publisher_count() == 0, timeout)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGUSR1],
                         ids=["SIGINT", "SIGTERM", "SIGHUP", "SIGUSR1"])
def test_start_stop_restart_under_one_harness(harness, node_factory, params_file, sig):
    node = node_factory(params_file)
    for run in range(3):
        if run:
            node.start()
        harness.handshake(timeout=15)
        # The old node's endpoints may still look matched (see test_stopped_node_drops_its_endpoints),
        # so the handshake alone does not prove the new one is there: retry until answered.
        answered = None
        deadline = lh.time.monotonic() + 15
        k = 0
        while answered is None and lh.time.monotonic() < deadline:
            k += 1
            answered = harness.command({"knee_flexion": 0.001 * k}, stamp=10_000_000_000 + 1000 * run + k,
                                       timeout=0.2)
        assert answered is not None, f"run {run}: no foot target within 15 s\n{node.logs()}"
        rc, took = node.stop(sig, timeout=STOP_WITHIN)
        assert rc == 0, f"run {run}: exit code {rc} after {signal.Signals(sig).name}\n{node.logs()}"
        assert took < STOP_WITHIN, f"run {run}: took {took:.2f} s to stop"
        err = node.stderr_text()
        bad = [ln for ln in err.splitlines() if "panic" in ln.lower() or " ERROR" in ln or ln.startswith("ERROR")]
        assert not bad, f"run {run}: error spam on shutdown:\n" + "\n".join(bad[:20])
        print(f"run {run}: {signal.Signals(sig).name} -> exit 0 in {took * 1000:.0f} ms")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_a_command_flood_stops_the_node(harness, node_factory, params_file, sig):
    """Shutdown under load: the signal goes out while commands are still arriving and being
    answered, and the node must still stop cleanly (exit 0, within STOP_WITHIN) rather than
    keep serving its backlog or hang. One try per signal, each with a fresh harness: after a
    flood into a restarted node the harness's reader can, rarely, stop accepting the node's
    repairs and acknowledge nothing more (a packet capture showed it; see
    test_node_backpressure.py for what the node does then), a different matter. (The node's
    signal listeners are registered once, before its event loop; this test passes with the
    earlier per-turn `ctrl_c()` too, so it does not single out that race, only the outcome.)"""
    node = node_factory(params_file)
    harness.handshake(timeout=15)
    targets = harness.col["foot_target"]
    before = len(targets)
    sent = 0

    def flood(n):
        # Tiny steps of 1e-5 rad (4 um of foot), back and forth within 0.01 rad of knee
        # flexion (no jump back to 0), so the step and speed limits accept every one.
        nonlocal sent
        for _ in range(n):
            sent += 1
            k = sent % 2000
            harness.pub["angles"].publish(harness.angles_msg({"knee_flexion": 1e-5 * min(k, 2000 - k)},
                                                             stamp=20_000_000_000 + sent))

    deadline = lh.time.monotonic() + 15
    while len(targets) < before + 200 and lh.time.monotonic() < deadline:
        flood(50)
    assert len(targets) >= before + 200, f"the node is not answering\n{node.logs()}"
    flood(200)  # still flooding while the signal goes out
    rc, took = node.stop(sig, timeout=STOP_WITHIN)
    assert rc == 0 and took < STOP_WITHIN, (
        f"{signal.Signals(sig).name} during a flood: exit code {rc} after {took:.2f} s "
        f"(killed if it did not stop within {STOP_WITHIN} s)\n{node.logs()}")
    print(f"{signal.Signals(sig).name} during a flood -> exit 0 in {took * 1000:.0f} ms")


def test_node_exits_nonzero_on_an_invalid_params_file(node_factory, tmp_path):
    bad = lh.write_params(tmp_path / "bad.yaml", "    patient: {femur_length: -1}\n")
    node = node_factory(bad)
    try:
        node.proc.wait(timeout=10)
    except lh.subprocess.TimeoutExpired:
        pytest.fail("the node kept running with femur_length -1")
    assert node.proc.returncode != 0
    assert "patient.femur_length" in node.stderr_text() + node.stdout_path.read_text()


def test_stopped_node_drops_its_endpoints(harness, node_factory, params_file):
    """After a clean SIGINT the harness sees the node's endpoints go (within 2 s), rather
    than waiting for the DDS lease (50 s) to expire: the participant's SEDP and SPDP
    disposes carry the key hash Fast DDS needs (vendor/rustdds/PATCHES.md)."""
    node = node_factory(params_file)
    harness.handshake()
    rc, _ = node.stop(signal.SIGINT)
    assert rc == 0
    t0 = lh.time.monotonic()
    gone = lh.wait_until(lambda: harness.pub["angles"].get_subscription_count() == 0
                         and harness.sub["foot_target"].get_publisher_count() == 0, 30)
    took = lh.time.monotonic() - t0
    print(f"endpoints unmatched {took:.1f} s after the node exited" if gone else "still matched after 30 s")
    assert gone and took < 2, f"the stopped node's endpoints stayed matched for {took:.1f} s"


def test_the_graph_shows_one_node_for_the_leg(harness, node_factory, params_file):
    """One participant and one node: every endpoint of the leg, the foot-target writer
    among them, belongs to the node itself."""
    node_factory(params_file)
    harness.handshake()
    names = set()

    def listed():
        names.clear()
        names.update(harness.node.get_node_names_and_namespaces())
        return ("leg_dh", "/") in names

    assert lh.wait_until(listed, 10), f"the node is not in the graph: {sorted(names)}"
    lh.time.sleep(1.0)  # any second node would have been announced with the first
    listed()
    ours = sorted(n for n, _ in names if n.startswith("leg_dh"))
    assert ours == ["leg_dh"], f"the leg is more than one node in the graph: {ours}"
    writers = harness.node.get_publishers_info_by_topic(lh.TOPICS["foot_target"])
    assert [(w.node_name, w.node_namespace) for w in writers] == [("leg_dh", "/")], writers
