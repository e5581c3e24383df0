"""Shared fixtures: the release binary and helpers to run it."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def leg_dh_bin() -> str:
    path = os.environ.get("LEG_DH_BIN", str(ROOT / "target" / "release" / "leg_dh"))
    if not os.access(path, os.X_OK):
        pytest.fail(f"leg_dh binary not found at {path}: build it with `cargo build --release`")
    return path


def run_fk(binary, lines, *args):
    """Runs `leg_dh fk` over `lines` and returns the parsed JSON objects."""
    proc = subprocess.run(
        [binary, "fk", *args],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return [json.loads(line) for line in proc.stdout.splitlines()]
