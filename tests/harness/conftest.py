"""Fixtures for the node tests: a fresh domain id, an rclpy harness and `leg_dh node` per test.

The whole pytest run is inside one loopback-only namespace (launch_scripts/harness.sh, or
`launch_scripts/netns.sh -- bash -c '. launch_scripts/env.sh && python -m pytest tests/harness'`);
the DDS fixtures refuse to start outside one. test_smoke.py makes its own namespaces and
does not use these fixtures.
"""

import os
import socket
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import legdh_harness as lh  # noqa: E402


def _in_loopback_namespace():
    return sorted(n for _, n in socket.if_nameindex()) == ["lo"]


@pytest.fixture(scope="session")
def node_bin():
    path = lh.leg_dh_bin()
    if not os.access(path, os.X_OK):
        pytest.fail(f"leg_dh binary not found at {path}: build it with `cargo build --release`")
    return path


@pytest.fixture
def domain_id():
    return lh.next_domain_id()


@pytest.fixture
def dds_ok():
    if not _in_loopback_namespace():
        pytest.fail("DDS tests must run in a loopback-only namespace: "
                    "launch_scripts/harness.sh (or netns.sh -- ... pytest tests/harness)")


@pytest.fixture
def params_file(tmp_path):
    return lh.write_params(tmp_path / "params.yaml")


@pytest.fixture
def harness(dds_ok, domain_id):
    h = lh.Harness(domain_id)
    try:
        yield h
    finally:
        h.close()


@pytest.fixture
def node_factory(dds_ok, node_bin, domain_id, tmp_path, request):
    """node_factory(params_file=None, extra_args=()) -> a started NodeProcess; all stopped by pid."""
    started = []

    def make(params=None, extra_args=(), name=None):
        p = params or lh.write_params(tmp_path / f"params{len(started)}.yaml")
        n = lh.NodeProcess(p, domain_id, tmp_path, extra_args=extra_args,
                           name=name or f"node{len(started)}")
        started.append(n)
        return n.start()

    yield make
    failed = getattr(request.node, "rep_call", None)
    for n in started:
        if n.running():
            n.stop(timeout=5)
        n.kill()
        if failed is not None and failed.failed:
            print(f"\n=== {n.name}: {' '.join(map(str, n.cmd))}\n{n.logs()}")


@pytest.fixture
def urdf_of(tmp_path):
    def make(params):
        return lh.urdf_for(params, tmp_path / f"{Path(params).stem}.urdf")
    return make


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


def pytest_sessionfinish(session, exitstatus):
    lh.NodeProcess.kill_all()


@pytest.fixture
def client(harness, node_factory, params_file):
    """rclpy's parameter client of a node on the default parameters (`.node_proc`: the
    node)."""
    node = node_factory(params_file)
    harness.handshake(outputs=("foot_target", "robot_description"))
    c = lh.param_client(harness)
    c.node_proc = node
    return c
