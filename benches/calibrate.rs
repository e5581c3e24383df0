//! The online calibration update (what the node does per tracking sample with
//! `coupling.learn`) beside one measurement of the same sample, in the same run. The
//! samples are a simulated session of the unseen patient (two knee sweeps), measured by
//! the one pipeline the node uses (`Sampler`), so the update sees realistic poses and
//! flexion. Figures in BENCHMARKS.md.
//!
//! Run: `cargo bench --bench calibrate -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use leg_dh::calibrate::{HipCenter, KneeCurves};
use leg_dh::measure::{Body, Outcome, Sample, Sampler, TrackedPose};
use leg_dh::model::Joint;
use leg_dh::node::learning::Learner;
use leg_dh::params::LegConfig;
use leg_dh::sim::{Preset, Session, SimOptions};

#[path = "../tests/common/counting.rs"]
mod counting;

/// Allocations per call of `f` over `n` calls.
fn allocations_per_call(label: &str, n: usize, mut f: impl FnMut(usize)) {
    let before = counting::allocations();
    for i in 0..n {
        f(i);
    }
    let per_call = (counting::allocations() - before) as f64 / n as f64;
    println!("allocations per call, {label}: {per_call}");
}

/// 20 s of the unseen patient at 120 Hz (2,400 samples, two full knee sweeps), measured
/// with the session's CT configuration.
fn session() -> (LegConfig, Vec<Sample<()>>) {
    let options = SimOptions {
        duration: 20.0,
        ..Preset::Unseen.options()
    };
    let session = Session::new(options).expect("simulated session");
    let config = session.config().clone();
    let measurer = config.measurer().expect("session config");
    let mut sampler: Sampler<()> = Sampler::new(
        config.tracking.pairing_tolerance,
        config.tracking.plausibility(),
    );
    let (mut out, mut skipped) = (Vec::new(), Vec::new());
    for s in session.samples() {
        for (body, pose) in Body::ALL.into_iter().zip(s.tracked) {
            let q = pose.rotation;
            sampler.push(
                body,
                TrackedPose {
                    stamp_ns: s.stamp_ns,
                    frame_id: leg_dh::sim::TRACKING_FRAME.into(),
                    position: pose.translation.vector.into(),
                    orientation: [q.i, q.j, q.k, q.w],
                    tag: (),
                },
                &measurer,
                |_| true,
                &mut out,
                &mut skipped,
            );
        }
    }
    let samples: Vec<Sample<()>> = out
        .into_iter()
        .filter_map(|o| match o {
            Outcome::Measured(s) => Some(*s),
            _ => None,
        })
        .collect();
    assert_eq!(
        samples.len(),
        session.len(),
        "every simulated sample measured"
    );
    (config, samples)
}

fn calibrate(c: &mut Criterion) {
    let (config, samples) = session();
    let measurer = config.measurer().expect("session config");
    let n = samples.len();
    let flexion = |s: &Sample<()>| s.measurement.angles.get(Joint::KneeFlexion);
    let translations = |s: &Sample<()>| {
        let a = &s.measurement.angles;
        [
            a.get(Joint::KneeSliding),
            a.get(Joint::KneeMedial),
            a.get(Joint::KneeGap),
        ]
    };

    // Allocation counts (the per-estimator zero is also asserted by
    // tests/calibrate_no_alloc.rs on every test run).
    let mut learner = Learner::new(&measurer, &config.uncertainty).expect("learner");
    allocations_per_call("Learner::update", 10_000, |i| {
        black_box(learner.update(&samples[i % n]));
    });
    allocations_per_call("Measurer::measure (baseline)", 10_000, |i| {
        let s = &samples[i % n];
        let _ = black_box(measurer.measure(&s.pelvis, &s.femur, &s.tibia));
    });

    let mut g = c.benchmark_group("calibrate");
    g.throughput(Throughput::Elements(1));
    let mut learner = Learner::new(&measurer, &config.uncertainty).expect("learner");
    let mut i = 0usize;
    g.bench_function("learner_update", |b| {
        b.iter(|| {
            black_box(learner.update(black_box(&samples[i % n])));
            i += 1;
        })
    });
    let mut hip = HipCenter::new();
    let mut i = 0usize;
    g.bench_function("hip_center_update", |b| {
        b.iter(|| {
            let s = &samples[i % n];
            hip.update(black_box(&s.pelvis), black_box(&s.femur));
            i += 1;
        })
    });
    let knots = leg_dh::calibrate::knot_grid(-5f64.to_radians(), 140f64.to_radians());
    let prior = vec![0.0; knots.len()];
    let mut knee = KneeCurves::new(&knots, [&prior, &prior, &prior]).expect("knots");
    let mut i = 0usize;
    g.bench_function("knee_curves_update", |b| {
        b.iter(|| {
            let s = &samples[i % n];
            knee.update(black_box(flexion(s)), black_box(translations(s)));
            i += 1;
        })
    });
    let mut i = 0usize;
    g.bench_function("measure_baseline", |b| {
        b.iter(|| {
            let s = &samples[i % n];
            i += 1;
            measurer.measure(
                black_box(&s.pelvis),
                black_box(&s.femur),
                black_box(&s.tibia),
            )
        })
    });
    g.finish();

    // What the node does once a second with learning on: solve the estimate, take the
    // learned curves and build the message (allocates; not per sample).
    let mut learner = Learner::new(&measurer, &config.uncertainty).expect("learner");
    for s in &samples {
        learner.update(s);
    }
    let mut g = c.benchmark_group("calibrate_once_a_second");
    g.bench_function("estimate_and_message", |b| {
        b.iter(|| {
            let e = learner.tick();
            let m = learner.message(&e, leg_dh::msgs::Time::default());
            (e.knots.len(), m.samples)
        })
    });
    g.finish();
}

criterion_group!(benches, calibrate);
criterion_main!(benches);
