//! FK, the Jacobian and the URDF all derive from the leg table (src/model/table.rs):
//! change rows of the table and all three change together. The URDF of the changed
//! table, loaded by the `k` crate (an independent URDF library), must agree with the FK
//! and the Jacobian of the same table, while all three differ from the unchanged leg.
//! tests/python/test_table_pinocchio.py checks the same tables with Pinocchio.

use nalgebra::{Matrix3, Vector3};

use leg_dh::model::leg::FOOT_FRAME;
use leg_dh::model::table::{LEFT, RIGHT};
use leg_dh::model::{pelvis_from_w, Anatomical, Leg, LegTable, JOINT_COUNT};
use leg_dh::params::LegConfig;
use leg_dh::urdf::LinkTree;

/// The right leg with three rows changed: an offset `a` on the knee-flexion link, a
/// 60° twist instead of 90° on the varus link, and the medial link's fixed θ turned.
const CHANGED: LegTable = {
    let mut t = RIGHT;
    t.rows[4].a = 0.012;
    t.rows[6].alpha = std::f64::consts::FRAC_PI_3;
    t.rows[7].theta = -1.2;
    t
};
const CHANGED_LEFT: LegTable = CHANGED.mirrored();

const POSES: [[f64; JOINT_COUNT]; 3] = [
    [0.01, 0.4, 0.1, -0.2, 1.2, 0.01, 0.05, 0.001, 0.002, 0.3],
    [0.0, 1.1, -0.3, 0.5, 0.2, -0.01, -0.1, -0.002, 0.0, -0.4],
    [-0.02, -0.2, 0.25, 0.1, 2.0, 0.02, 0.12, 0.0015, 0.003, 0.1],
];

fn urdf_text(leg: &Leg) -> String {
    let tree = LinkTree::new(leg, &LegConfig::builtin().limits);
    urdf_rs::write_to_string(&tree.robot()).expect("URDF text")
}

fn k_chain(text: &str, name: &str) -> k::SerialChain<f64> {
    let dir = std::env::temp_dir().join(format!("leg_dh_table_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(format!("{name}.urdf"));
    std::fs::write(&path, text).expect("URDF written");
    let chain = k::Chain::<f64>::from_urdf_file(&path).expect("k loads the URDF");
    let foot = chain.find_link("foot").expect("foot link");
    k::SerialChain::from_end(foot)
}

/// The foot's pose and anatomical Jacobian in the URDF root (`pelvis`), by the model.
fn model_foot(
    leg: &Leg,
    a: &Anatomical,
) -> (
    Vector3<f64>,
    Matrix3<f64>,
    nalgebra::SMatrix<f64, 6, JOINT_COUNT>,
) {
    let q = leg.to_dh(a);
    let root = pelvis_from_w();
    let foot = root * leg.frame(&q, FOOT_FRAME);
    let j = leg.to_anatomical_jacobian(&leg.foot_jacobian(&q));
    let r = *root.rotation.matrix();
    let mut jr = j;
    for c in 0..JOINT_COUNT {
        let v = r * j.fixed_view::<3, 1>(0, c);
        let w = r * j.fixed_view::<3, 1>(3, c);
        jr.fixed_view_mut::<3, 1>(0, c).copy_from(&v);
        jr.fixed_view_mut::<3, 1>(3, c).copy_from(&w);
    }
    (foot.translation.vector, *foot.rotation.matrix(), jr)
}

fn check_against_k(table: &'static LegTable, name: &str) -> f64 {
    let leg = Leg::from_table(table, 0.453, 0.372).expect("leg");
    let arm = k_chain(&urdf_text(&leg), name);
    let mut worst: f64 = 0.0;
    for pose in POSES {
        let (p, r, j) = model_foot(&leg, &Anatomical(pose));
        arm.set_joint_positions_unchecked(&pose);
        arm.update_transforms();
        let t = arm.end_transform();
        let kp = t.translation.vector;
        // k is on another nalgebra version: compared entry by entry.
        let kr = t.rotation.to_rotation_matrix();
        let km = kr.matrix();
        worst = worst.max((p - Vector3::new(kp[0], kp[1], kp[2])).abs().max());
        for row in 0..3 {
            for c in 0..3 {
                worst = worst.max((r[(row, c)] - km[(row, c)]).abs());
            }
        }
        let kj = k::jacobian(&arm);
        for row in 0..6 {
            for c in 0..JOINT_COUNT {
                worst = worst.max((j[(row, c)] - kj[(row, c)]).abs());
            }
        }
    }
    worst
}

#[test]
fn a_changed_table_changes_fk_jacobian_and_urdf_together_and_k_agrees() {
    for (table, name) in [
        (&RIGHT, "right"),
        (&LEFT, "left"),
        (&CHANGED, "changed"),
        (&CHANGED_LEFT, "changed_left"),
    ] {
        let worst = check_against_k(table, name);
        assert!(worst < 1e-12, "{name}: k and the model differ by {worst:e}");
    }
    // And the change is real in all three: the URDF text, the foot and the Jacobian.
    let plain = Leg::from_table(&RIGHT, 0.453, 0.372).unwrap();
    let changed = Leg::from_table(&CHANGED, 0.453, 0.372).unwrap();
    assert_ne!(urdf_text(&plain), urdf_text(&changed));
    let a = Anatomical(POSES[0]);
    let (p0, _, j0) = model_foot(&plain, &a);
    let (p1, _, j1) = model_foot(&changed, &a);
    assert!(
        (p0 - p1).norm() > 0.01,
        "the foot moved {} m",
        (p0 - p1).norm()
    );
    assert!((j0 - j1).abs().max() > 0.01);
}

/// Where the Pinocchio check (tests/python/test_table_pinocchio.py) finds the tables'
/// URDFs and the model's foot poses and Jacobians at POSES.
fn oracle_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/table_oracle")
}

#[test]
fn writes_the_changed_tables_for_the_pinocchio_check() {
    let dir = oracle_dir();
    std::fs::create_dir_all(&dir).expect("oracle dir");
    for (table, name) in [(&CHANGED, "changed"), (&CHANGED_LEFT, "changed_left")] {
        let leg = Leg::from_table(table, 0.453, 0.372).expect("leg");
        std::fs::write(dir.join(format!("{name}.urdf")), urdf_text(&leg)).expect("URDF");
        let samples: Vec<serde_json::Value> = POSES
            .iter()
            .map(|pose| {
                let (p, r, j) = model_foot(&leg, &Anatomical(*pose));
                serde_json::json!({
                    "anatomical": pose,
                    "foot_position": [p.x, p.y, p.z],
                    "foot_rotation": (0..3).map(|i| (0..3).map(|c| r[(i, c)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
                    "foot_jacobian": (0..6).map(|i| (0..JOINT_COUNT).map(|c| j[(i, c)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
                })
            })
            .collect();
        std::fs::write(
            dir.join(format!("{name}.json")),
            serde_json::to_string_pretty(&samples).expect("json"),
        )
        .expect("json written");
    }
}
