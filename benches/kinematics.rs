//! FK and Jacobian of the leg beside the `k` crate (openrr) loading the generated URDF,
//! in the same run. Figures and the command are recorded in BENCHMARKS.md.
//!
//! Run: `cargo bench --bench kinematics`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use leg_dh::model::{Anatomical, LegFrames};
use leg_dh::params::LegConfig;

#[path = "../tests/common/counting.rs"]
mod counting;

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/leg_9dof.urdf");
const POSE: [f64; 10] = [0.01, 0.5, 0.1, 0.2, 1.0, 0.01, 0.05, 0.001, 0.002, 0.1];

fn allocations_per_call(label: &str, mut f: impl FnMut()) {
    const N: usize = 10_000;
    let before = counting::allocations();
    for _ in 0..N {
        f();
    }
    let per_call = (counting::allocations() - before) as f64 / N as f64;
    println!("allocations per call, {label}: {per_call}");
}

fn kinematics(c: &mut Criterion) {
    let leg = LegConfig::builtin().leg().expect("default leg");
    let q = leg.to_dh(&Anatomical(POSE));
    let anat = Anatomical(POSE);
    let chain = k::Chain::<f64>::from_urdf_file(URDF).expect("generated URDF loads in k");
    let foot = chain.find_link("foot").expect("foot link in URDF");
    let arm = k::SerialChain::from_end(foot);
    arm.set_joint_positions(&POSE).expect("10 joint values");
    arm.update_transforms();

    // The two implementations must agree before their speed is worth comparing.
    let ours = leg_dh::model::pelvis_from_w() * leg.foot_pose(&q);
    let theirs = arm.end_transform().translation.vector; // k's own nalgebra version
    let d = (0..3)
        .map(|i| (ours.translation.vector[i] - theirs[i]).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-12, "k and leg_dh disagree on the foot by {d} m");

    let mut frames = LegFrames::default();
    allocations_per_call("leg_dh foot_pose", || {
        black_box(leg.foot_pose(black_box(&q)));
    });
    allocations_per_call("leg_dh forward_kinematics (all frames)", || {
        leg.forward_kinematics(black_box(&q), &mut frames);
    });
    allocations_per_call("leg_dh foot_jacobian", || {
        black_box(leg.foot_jacobian(black_box(&q)));
    });
    allocations_per_call("k set_joint_positions + update_transforms", || {
        arm.set_joint_positions_unchecked(black_box(&POSE));
        black_box(arm.update_transforms());
    });

    let mut g = c.benchmark_group("fk_foot");
    // Ours includes the anatomical → DH mapping, since k takes anatomical values.
    g.bench_function("leg_dh", |b| {
        b.iter(|| leg.foot_pose(&leg.to_dh(&black_box(anat))))
    });
    g.bench_function("k", |b| {
        b.iter(|| {
            arm.set_joint_positions(black_box(&POSE))
                .expect("10 values");
            arm.update_transforms();
            arm.end_transform()
        })
    });
    g.finish();

    let mut g = c.benchmark_group("fk_all_frames");
    g.bench_function("leg_dh", |b| {
        b.iter(|| {
            leg.forward_kinematics(&leg.to_dh(&black_box(anat)), &mut frames);
            frames.frames[10].translation.x
        })
    });
    g.bench_function("k", |b| {
        b.iter(|| {
            arm.set_joint_positions(black_box(&POSE))
                .expect("10 values");
            arm.update_transforms()
        })
    });
    g.finish();

    let mut g = c.benchmark_group("jacobian");
    g.bench_function("leg_dh", |b| {
        b.iter(|| leg.foot_jacobian(&leg.to_dh(&black_box(anat))))
    });
    g.bench_function("k", |b| {
        b.iter(|| {
            arm.set_joint_positions(black_box(&POSE))
                .expect("10 values");
            k::jacobian(&arm)
        })
    });
    g.finish();
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
