//! The generated URDF, loaded by the `k` crate (an independent URDF kinematics library),
//! against the model's own DH forward kinematics: a URDF oracle that needs no Python.
//! Random sides, segment lengths and joint values; the knee, tibia top and foot links
//! are compared in the URDF root (`pelvis`).

use nalgebra::Vector3;
use proptest::prelude::*;

use leg_dh::model::leg::{FOOT_FRAME, KNEE_FRAME, TIBIA_TOP_FRAME};
use leg_dh::model::{pelvis_from_w, Anatomical, Side, JOINT_COUNT};
use leg_dh::params::LegConfig;

const TOL: f64 = 1e-12;

/// A link's pose in k's world (the URDF root), as (position, rotation rows).
fn k_pose(chain: &k::Chain<f64>, link: &str) -> (Vector3<f64>, [[f64; 3]; 3]) {
    let node = chain
        .find_link(link)
        .unwrap_or_else(|| panic!("no link {link} in the URDF"));
    let t = node
        .world_transform()
        .unwrap_or_else(|| panic!("{link} has no world transform"));
    let p = t.translation.vector;
    let r = t.rotation.to_rotation_matrix();
    let m = r.matrix();
    (
        Vector3::new(p[0], p[1], p[2]),
        std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)])),
    )
}

fn case() -> impl Strategy<Value = (Side, f64, f64, [f64; JOINT_COUNT])> {
    (
        prop_oneof![Just(Side::Right), Just(Side::Left)],
        0.30f64..0.60,
        0.25f64..0.50,
        // Anatomical values well inside and beyond the default ranges (k is told not to
        // clamp): rotations ±1.2 rad, translations ±30 mm.
        proptest::array::uniform10(-1.0f64..1.0),
    )
        .prop_map(|(side, femur, tibia, u)| {
            let mut a = [0.0; JOINT_COUNT];
            for (i, v) in u.iter().enumerate() {
                a[i] = if matches!(i, 0 | 5 | 7 | 8) {
                    0.03 * v
                } else {
                    1.2 * v
                };
            }
            (side, femur, tibia, a)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]
    #[test]
    fn k_on_the_generated_urdf_matches_the_dh_model((side, femur, tibia, a) in case()) {
        let mut config = LegConfig::builtin();
        config.side = side;
        config.femur_length = femur;
        config.tibia_length = tibia;
        let text = leg_dh::urdf::LinkTree::new(&config.leg().expect("a valid config gives a leg"), &config.limits)
            .urdf()
            .expect("a valid config gives a URDF");
        let dir = std::env::temp_dir().join(format!("leg_dh_urdf_k_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("leg.urdf");
        std::fs::write(&path, text).expect("URDF written");
        let chain = k::Chain::<f64>::from_urdf_file(&path).expect("k loads the generated URDF");
        // Movable joints in URDF order are the canonical joints in DH order.
        prop_assert_eq!(chain.dof(), JOINT_COUNT);
        chain.set_joint_positions_unchecked(&a);
        chain.update_transforms();

        let leg = config.leg().expect("a valid config gives a leg");
        let q = leg.to_dh(&Anatomical(a));
        for (link, frame) in [("knee", KNEE_FRAME), ("tibia_top", TIBIA_TOP_FRAME), ("foot", FOOT_FRAME)] {
            let ours = pelvis_from_w() * leg.frame(&q, frame);
            let (p, r) = k_pose(&chain, link);
            let dp = (ours.translation.vector - p).abs().max();
            prop_assert!(dp < TOL, "{} {:?}: position differs by {} m", link, side, dp);
            let m = ours.rotation.matrix();
            let dr = (0..9).map(|k| (m[(k / 3, k % 3)] - r[k / 3][k % 3]).abs()).fold(0.0, f64::max);
            prop_assert!(dr < TOL, "{} {:?}: rotation differs by {}", link, side, dr);
        }
    }
}
