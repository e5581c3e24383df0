//! The per-command path at 1 kHz: the node core's whole handling of one command
//! (`Core::on_angles`: stamp, limits, procedure, FK, window rule, the target message), and
//! the window rule alone against the history a 1 kHz stream leaves: a few targets for a
//! stream under the speed limit, a full 1 s window (1,000 targets) for one at the limit
//! itself, the worst case. Beside them, in the same run, the check of a first target
//! (everything but the window). Figures in BENCHMARKS.md.
//!
//! Run: `cargo bench --bench commands`

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use leg_dh::model::{pelvis_from_w, Anatomical, Joint};
use leg_dh::msgs::{Header, LegJointAngles, Time};
use leg_dh::node::commands::{CommandGate, CommandModel, Placement};
use leg_dh::node::core::Core;
use leg_dh::params::LegConfig;
use leg_dh::params::Settings;

const L10: f64 = 0.372;
const PERIOD: Duration = Duration::from_millis(1);

fn knee(theta: f64) -> Anatomical {
    let mut a = Anatomical::STRAIGHT;
    a.set(Joint::KneeFlexion, theta);
    a
}

/// A gate that has published `n` targets of a 1 kHz knee stream moving the foot at
/// `fraction` of max_foot_speed; the next command and its arrival.
fn streamed(m: &CommandModel, n: usize, fraction: f64) -> (CommandGate, Anatomical, Instant) {
    let place = Placement {
        frame_from_w: pelvis_from_w(),
        measured_foot: None,
    };
    let dtheta = fraction * m.limits.max_foot_speed * PERIOD.as_secs_f64() / L10;
    let mut g = CommandGate::new();
    let t0 = Instant::now();
    for k in 0..n {
        let at = t0 + PERIOD * k as u32;
        let a = g
            .check(m, knee(dtheta * k as f64), "", &place, at)
            .expect("within the limits");
        g.commit(m, &a, at);
    }
    (g, knee(dtheta * n as f64), t0 + PERIOD * n as u32)
}

fn commands(c: &mut Criterion) {
    let settings = Settings::defaults();
    let config = LegConfig::builtin();
    let m = CommandModel::new(
        &config,
        config.leg().expect("default"),
        config.knee_coupling().expect("default"),
        settings.node.limits,
        false,
    );
    let place = Placement {
        frame_from_w: pelvis_from_w(),
        measured_foot: None,
    };
    let mut g = c.benchmark_group("command");
    g.bench_function("first_target_check", |b| {
        let gate = CommandGate::new();
        let now = Instant::now();
        b.iter(|| gate.check(&m, black_box(knee(0.01)), "", &place, now))
    });
    for (name, fraction) in [("under_the_limit", 0.5), ("at_the_limit", 1.0)] {
        let (gate, next, at) = streamed(&m, 1_200, fraction);
        eprintln!("{name}: {} earlier targets bind", gate.window_len());
        g.bench_function(format!("check_1khz_{name}"), |b| {
            b.iter(|| gate.check(&m, black_box(next), "", &place, at))
        });
        g.bench_function(format!("check_and_commit_1khz_{name}"), |b| {
            b.iter_batched_ref(
                || gate.clone(),
                |gate| {
                    let a = gate.check(&m, next, "", &place, at).expect("within");
                    gate.commit(&m, &a, at);
                },
                BatchSize::SmallInput,
            )
        });
    }
    // The core's whole path for one command of a 1 kHz stream under the limit.
    g.bench_function("core_on_angles_1khz", |b| {
        let mut core = Core::new(settings.clone(), "leg_dh").expect("defaults");
        let t0 = Instant::now();
        let mut k = 0u64;
        b.iter(|| {
            k += 1;
            let at = t0 + PERIOD * k as u32;
            let back_and_forth = (k % 2000).min(2000 - k % 2000);
            let theta = 1e-4 * back_and_forth as f64;
            let msg = LegJointAngles::from_anatomical(
                Header {
                    stamp: Time::from_nanos(1_000_000_000 + 1_000_000 * k as i64),
                    frame_id: String::new(),
                },
                &knee(theta),
                String::new(),
            );
            let r = core.on_angles(&msg, at);
            assert!(r.is_ok(), "{r:?}");
            core.target_sent(true);
            r
        })
    });
    g.finish();
}

criterion_group!(benches, commands);
criterion_main!(benches);
