"""A changed leg table (tests/table_derives.rs: an offset on the knee-flexion link, a 60°
twist on the varus link, the medial link's fixed θ turned), right and left: Pinocchio
loads the URDF generated from it, and its foot pose and Jacobian (LOCAL_WORLD_ALIGNED,
in the URDF root) must equal the model's FK and Jacobian of the same table. The Rust test
writes target/table_oracle/ (cargo test runs before this in launch_scripts/test.sh).
"""

import json

import numpy as np
import pinocchio as pin
import pytest

from conftest import ROOT

NAMES = [
    "body_align", "hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion",
    "knee_sliding", "knee_varus", "knee_medial", "knee_gap", "knee_rotation",
]
TOL = 1e-12
DIR = ROOT / "target" / "table_oracle"


@pytest.mark.parametrize("name", ["changed", "changed_left"])
def test_pinocchio_on_a_changed_table_matches_its_fk_and_jacobian(name):
    urdf, samples = DIR / f"{name}.urdf", DIR / f"{name}.json"
    assert urdf.exists() and samples.exists(), (
        f"{DIR} lacks {name}: run `cargo test --release --test table_derives` first")
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    foot = model.getFrameId("foot")
    for s in json.loads(samples.read_text()):
        q = pin.neutral(model)
        cols = []
        for jname, value in zip(NAMES, s["anatomical"]):
            j = model.joints[model.getJointId(jname)]
            q[j.idx_q] = value
            cols.append(j.idx_v)
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        m = data.oMf[foot]
        np.testing.assert_allclose(m.translation, s["foot_position"], rtol=0, atol=TOL)
        np.testing.assert_allclose(m.rotation, s["foot_rotation"], rtol=0, atol=TOL)
        jac = pin.getFrameJacobian(model, data, foot, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(jac[:, cols], s["foot_jacobian"], rtol=0, atol=TOL)
