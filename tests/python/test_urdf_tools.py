"""The generated URDFs pass urdfdom's check_urdf (the parser ROS tools use)."""

import shutil
import subprocess

import pytest

from conftest import ROOT


def check_urdf(path):
    exe = shutil.which("check_urdf")
    if exe is None:
        pytest.fail("check_urdf not installed (Debian liburdfdom-tools; launch_scripts/setup.sh installs it)")
    proc = subprocess.run([exe, str(path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def test_checked_in_urdf_passes_check_urdf():
    out = check_urdf(ROOT / "urdf" / "leg_9dof.urdf")
    assert "root Link: pelvis" in out
    assert "foot" in out


def test_left_leg_urdf_passes_check_urdf(leg_dh_bin, tmp_path):
    cfg = tmp_path / "left.yaml"
    cfg.write_text("leg_dh:\n  ros__parameters:\n    patient: {side: left}\n")
    urdf = tmp_path / "left.urdf"
    subprocess.run([leg_dh_bin, "urdf", "--config", str(cfg), "-o", str(urdf)], check=True)
    check_urdf(urdf)


def test_bad_config_is_refused_by_the_cli_naming_the_key(leg_dh_bin, tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("leg_dh:\n  ros__parameters:\n    patient: {femur_length: -1}\n")
    proc = subprocess.run([leg_dh_bin, "urdf", "--config", str(cfg)], capture_output=True, text=True)
    assert proc.returncode != 0
    assert "patient.femur_length" in proc.stderr
