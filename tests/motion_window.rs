//! The motion limits over every window, as a property of random command sequences and
//! arrival times (bursts, clumps, pauses, re-sent poses): across every pair of published
//! targets within `motion_window`, the held target moves and turns no more than the step
//! plus the speed times the time between them, checked here by brute force over all
//! pairs with its own geometry (quaternion angles), and a stream within the speed limits
//! is never refused. Runs in the debug build too (`cargo test --test motion_window`).

use std::time::{Duration, Instant};

use leg_dh::model::{pelvis_from_w, Anatomical, Joint};
use leg_dh::node::commands::{CommandGate, CommandModel, Placement};
use leg_dh::params::LegConfig;
use leg_dh::params::MotionLimits;
use nalgebra::{IsometryMatrix3, UnitQuaternion};
use proptest::prelude::*;

const L10: f64 = 0.372;

fn model(limits: MotionLimits) -> CommandModel {
    let config = LegConfig::builtin();
    CommandModel::new(
        &config,
        config.leg().unwrap(),
        config.knee_coupling().unwrap(),
        limits,
        false,
    )
}

fn root() -> Placement {
    Placement {
        frame_from_w: pelvis_from_w(),
        measured_foot: None,
    }
}

/// The angle between two orientations from their quaternions (not the gate's formula).
fn turn(a: &IsometryMatrix3<f64>, b: &IsometryMatrix3<f64>) -> f64 {
    let qa = UnitQuaternion::from_rotation_matrix(&a.rotation);
    let qb = UnitQuaternion::from_rotation_matrix(&b.rotation);
    let d = qa.inverse() * qb;
    2.0 * d.imag().norm().atan2(d.w.abs())
}

/// Every pair (i, j) of published targets: target i held until the arrival of i + 1,
/// target j held from its arrival; within the window the pair obeys the limits.
fn window_rule_holds(
    l: &MotionLimits,
    published: &[(IsometryMatrix3<f64>, Duration)],
) -> Result<(), String> {
    let w = l.motion_window;
    for j in 1..published.len() {
        for i in 0..j {
            let (pi, _) = published[i];
            let (pj, aj) = published[j];
            let until = published[i + 1].1;
            let gap = aj.saturating_sub(until).as_secs_f64();
            if gap >= w {
                continue;
            }
            let d = (pj.translation.vector - pi.translation.vector).norm();
            let r = turn(&pi, &pj);
            let (dmax, rmax) = (
                l.max_foot_step + l.max_foot_speed * gap,
                l.max_foot_rotation_step + l.max_foot_angular_speed * gap,
            );
            if d > dmax + 1e-9 || r > rmax + 1e-9 {
                return Err(format!(
                    "targets {i} and {j}, {gap:.6} s apart: {d:.6} m (at most {dmax:.6}), {r:.6} rad (at most {rmax:.6})"
                ));
            }
        }
    }
    Ok(())
}

fn limits() -> impl Strategy<Value = MotionLimits> {
    (
        0.002..0.03f64,
        0.01..0.2f64,
        0.02..1.0f64,
        0.1..4.0f64,
        0.1..2.0f64,
    )
        .prop_map(
            |(
                max_foot_step,
                max_foot_rotation_step,
                max_foot_speed,
                max_foot_angular_speed,
                motion_window,
            )| MotionLimits {
                max_foot_step,
                max_foot_rotation_step,
                max_foot_speed,
                max_foot_angular_speed,
                motion_window,
            },
        )
}

/// An arrival gap: none (one datagram), µs (a burst), ms (a stream), or a pause.
fn gap() -> impl Strategy<Value = Duration> {
    prop_oneof![
        3 => Just(Duration::ZERO),
        4 => (1u64..200).prop_map(Duration::from_micros),
        8 => (1u64..60).prop_map(Duration::from_millis),
        1 => (300u64..3000).prop_map(Duration::from_millis),
    ]
}

/// A command: a small move of the hip and knee from the last one, or the last one again.
fn moves() -> impl Strategy<Value = Vec<(Option<[f64; 3]>, Duration)>> {
    let step = prop_oneof![
        1 => Just(None),
        6 => (-0.06..0.06f64, -0.06..0.06f64, -0.06..0.06f64).prop_map(|(a, b, c)| Some([a, b, c])),
    ];
    proptest::collection::vec((step, gap()), 1..160)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn every_window_of_published_targets_obeys_the_limits(l in limits(), seq in moves()) {
        let m = model(l);
        let mut g = CommandGate::new();
        let t0 = Instant::now();
        let mut at = Duration::ZERO;
        let mut cmd = Anatomical::STRAIGHT;
        let mut published = Vec::new();
        for (mv, dt) in seq {
            at += dt;
            let mut next = cmd;
            if let Some([h, k, r]) = mv {
                next.set(Joint::HipFlexion, (cmd.get(Joint::HipFlexion) + h).clamp(0.0, 1.5));
                next.set(Joint::KneeFlexion, (cmd.get(Joint::KneeFlexion) + k).clamp(0.0, 1.5));
                next.set(Joint::HipRotation, (cmd.get(Joint::HipRotation) + r).clamp(-0.5, 0.5));
            }
            if let Ok(a) = g.check(&m, next, "", &root(), t0 + at) {
                g.commit(&m, &a, t0 + at);
                published.push((a.target, at));
                cmd = next;
            }
        }
        prop_assert!(window_rule_holds(&l, &published).is_ok(), "{:?}", window_rule_holds(&l, &published));
    }

    #[test]
    fn a_stream_within_the_speed_limits_is_never_refused(
        l in limits(),
        seq in proptest::collection::vec((0.0..1.0f64, prop::bool::ANY, gap()), 1..300),
    ) {
        // Knee flexion alone: the foot moves along an arc of radius L10 (a chord is no
        // longer than its arc) and turns by the flexion change.
        let m = model(l);
        let mut g = CommandGate::new();
        let t0 = Instant::now();
        let mut at = Duration::ZERO;
        let mut knee = 0.0;
        for (k, (u, up, dt)) in seq.into_iter().enumerate() {
            at += dt;
            let s = dt.as_secs_f64();
            let most = (l.max_foot_step / L10)
                .min(0.9 * l.max_foot_speed * s / L10)
                .min(l.max_foot_rotation_step)
                .min(0.9 * l.max_foot_angular_speed * s);
            let step = u * most * if up { 1.0 } else { -1.0 };
            if !(0.0..2.0).contains(&(knee + step)) {
                continue;
            }
            knee += step;
            let mut a = Anatomical::STRAIGHT;
            a.set(Joint::KneeFlexion, knee);
            let r = g.check(&m, a, "", &root(), t0 + at);
            prop_assert!(r.is_ok(), "command {}: {:?}", k, r);
            g.commit(&m, &r.unwrap(), t0 + at);
        }
    }
}
