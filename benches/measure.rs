//! Measurement + model + error per tracking sample, the covariance of its coupled foot
//! error, and the replay loop (pairing included) over a session's worth of poses. Figures in BENCHMARKS.md.
//!
//! Run: `cargo bench --bench measure`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use leg_dh::bag::TimedPose;
use leg_dh::measure::{InputNoise, MarkerBody, RigidPose};
use leg_dh::params::LegConfig;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};

/// Poses of the default calibration (each body's frame on its segment) at a flexed
/// knee: pelvis at the origin, femur flexed 30°, tibia flexed 60° more.
fn sample(i: usize) -> [([f64; 3], [f64; 4]); 3] {
    let wobble = 1e-4 * (i % 100) as f64;
    let femur = Rotation3::from_axis_angle(&Vector3::x_axis(), 0.5 + wobble);
    let tibia = femur * Rotation3::from_axis_angle(&Vector3::x_axis(), -1.0 - wobble);
    let knee = femur * Vector3::new(0.0, 0.0, -0.453);
    let q = |r: Rotation3<f64>| {
        let u = UnitQuaternion::from_rotation_matrix(&r);
        [u.i, u.j, u.k, u.w]
    };
    [
        ([0.0; 3], [0.0, 0.0, 0.0, 1.0]),
        ([0.0; 3], q(femur)),
        (knee.into(), q(tibia)),
    ]
}

fn measure(c: &mut Criterion) {
    let config = LegConfig::builtin();
    let measurer = config.measurer().expect("default config");
    let [p, f, t] = sample(0);
    let pelvis = RigidPose::from_parts("pelvis", p.0, p.1).expect("unit");
    let femur = RigidPose::from_parts("femur", f.0, f.1).expect("unit");
    let tibia = RigidPose::from_parts("tibia", t.0, t.1).expect("unit");

    let mut g = c.benchmark_group("measure");
    g.throughput(Throughput::Elements(1));
    g.bench_function("validate_poses_and_measure", |b| {
        b.iter(|| {
            let pelvis =
                RigidPose::from_parts("pelvis", black_box(p.0), black_box(p.1)).expect("unit");
            let femur =
                RigidPose::from_parts("femur", black_box(f.0), black_box(f.1)).expect("unit");
            let tibia =
                RigidPose::from_parts("tibia", black_box(t.0), black_box(t.1)).expect("unit");
            measurer.measure(&pelvis, &femur, &tibia)
        })
    });
    g.bench_function("measure_only", |b| {
        b.iter(|| measurer.measure(black_box(&pelvis), black_box(&femur), black_box(&tibia)))
    });
    // Beside it, in the same run: the first-order covariance of the same sample's coupled
    // foot error (four-marker tools, sub-millimetre noise).
    let tool = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.06, 0.0, 0.01),
        Vector3::new(0.0, 0.09, -0.005),
        Vector3::new(-0.03, 0.02, 0.07),
    ];
    let body = MarkerBody::new(&tool).expect("a tool");
    let noise = InputNoise {
        bodies: [body.clone(), body.clone(), body],
        marker_sigma: 1e-4,
        landmark_sigma: 5e-4,
        axis_sigma: 0.01,
        hip_center_sigma: Vector3::repeat(1e-3),
        curve_sigma: [5e-4; 3],
    };
    g.bench_function("foot_error_covariance", |b| {
        b.iter(|| {
            measurer
                .foot_error_covariance(
                    [black_box(&pelvis), black_box(&femur), black_box(&tibia)],
                    &noise,
                )
                .expect("a flexed knee")
        })
    });
    let cov = measurer
        .foot_error_covariance([&pelvis, &femur, &tibia], &noise)
        .expect("a flexed knee");
    g.bench_function("radius_99", |b| {
        b.iter(|| leg_dh::measure::radius::radius(black_box(&cov), 0.99))
    });
    g.finish();

    // A full default session: 25,776 samples of three bodies, paired and measured.
    const N: usize = 25_776;
    let mut streams: [Vec<TimedPose>; 3] = Default::default();
    for i in 0..N {
        let stamp = 1_700_000_000_000_000_000i64 + (i as i64) * 8_333_333;
        for (b, (pos, ori)) in sample(i).into_iter().enumerate() {
            streams[b].push(TimedPose {
                log_time_ns: stamp as u64 + b as u64,
                stamp_ns: stamp,
                frame_id: "tracking".into(),
                position: pos,
                orientation: ori,
            });
        }
    }
    let mut g = c.benchmark_group("replay_loop");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(20);
    g.bench_function("pair_and_measure_25776_samples", |b| {
        b.iter(|| {
            let r = leg_dh::replay::run(
                &config,
                &measurer,
                [&streams[0], &streams[1], &streams[2]],
                |_| {},
            );
            assert_eq!(r.rows.len(), N);
            r.rows.len()
        })
    });
    g.finish();
}

criterion_group!(benches, measure);
criterion_main!(benches);
