//! Offline replay: tracking topics of a bag → one [`Measurement`] per paired sample →
//! `errors.csv`, `summary.json` and the paper's figures. The same pairing and
//! measurement code the live node uses, run over a whole session at once.

pub mod csv;
pub mod plots;
pub mod summary;

use std::collections::BTreeMap;

use crate::bag::TimedPose;
use crate::measure::{
    Body, Measurement, Measurer, Outcome, RigidPose, Sampler, SkipReason, TrackedPose,
    OUTSIDE_WORKSPACE,
};
use crate::params::LegConfig;

/// One paired, measured sample.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    /// Bag (log) time of the pelvis pose, s.
    pub t: f64,
    /// Header stamp of the pelvis pose, ns: the sample's identity across replays.
    pub stamp_ns: i64,
    /// The pelvis and femur bodies' poses (what a functional hip-center fit needs).
    pub pelvis: RigidPose,
    /// The femur body's pose of the same sample.
    pub femur: RigidPose,
    /// The model against the tracked leg for this sample.
    pub m: Measurement,
}

/// What happened to every pose in the bag.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Counts {
    /// Poses read per body (pelvis, femur, tibia).
    pub messages: [usize; 3],
    /// Poses per body that found no partners within the pairing tolerance (or were
    /// dropped from a full queue).
    pub unpaired: [usize; 3],
    /// Poses per body whose stamp went backwards.
    pub out_of_order: [usize; 3],
    /// Paired samples refused by validation or measurement, by reason.
    pub invalid: BTreeMap<String, usize>,
}

/// The result of a replay: one row per measured sample, and what became of the rest.
pub struct Replay {
    /// The measured samples, in the order they were paired.
    pub rows: Vec<Row>,
    /// What happened to every pose.
    pub counts: Counts,
}

/// Runs the measurement over three per-body streams (each sorted by log time).
/// `progress` is called with the number of poses consumed so far.
pub fn run(
    config: &LegConfig,
    measurer: &Measurer,
    streams: [&[TimedPose]; 3],
    mut progress: impl FnMut(usize),
) -> Replay {
    let mut counts = Counts {
        messages: [streams[0].len(), streams[1].len(), streams[2].len()],
        ..Counts::default()
    };
    let mut sampler: Sampler<u64> = Sampler::new(
        config.tracking.pairing_tolerance,
        config.tracking.plausibility(),
    );
    let mut rows = Vec::with_capacity(streams[0].len());
    let (mut outcomes, mut skipped) = (Vec::new(), Vec::new());
    let mut next = [0usize; 3];
    let total: usize = counts.messages.iter().sum();
    let mut consumed = 0;
    loop {
        // Merge the three streams in log-time order, as a live subscriber would see them.
        let pick = (0..3)
            .filter(|b| next[*b] < streams[*b].len())
            .min_by_key(|b| streams[*b][next[*b]].log_time_ns);
        let Some(b) = pick else { break };
        let pose = &streams[b][next[b]];
        sampler.push(
            Body::ALL[b],
            TrackedPose {
                stamp_ns: pose.stamp_ns,
                frame_id: pose.frame_id.clone(),
                position: pose.position,
                orientation: pose.orientation,
                tag: pose.log_time_ns,
            },
            measurer,
            |_| true,
            &mut outcomes,
            &mut skipped,
        );
        next[b] += 1;
        consumed += 1;
        if consumed % 4096 == 0 || consumed == total {
            progress(consumed);
        }
        for o in outcomes.drain(..) {
            match o {
                Outcome::Measured(s) => rows.push(Row {
                    t: s.tags[0] as f64 * 1e-9,
                    stamp_ns: s.stamp_ns,
                    pelvis: s.pelvis,
                    femur: s.femur,
                    m: s.measurement,
                }),
                Outcome::Invalid(why) => *counts.invalid.entry(why).or_default() += 1,
                Outcome::Implausible(why) => {
                    *counts.invalid.entry(why.rule().to_owned()).or_default() += 1
                }
                Outcome::Filtered => {}
            }
        }
        tally(&mut counts, skipped.drain(..));
    }
    sampler.finish(&mut skipped);
    tally(&mut counts, skipped.drain(..));
    Replay { rows, counts }
}

fn refused(counts: &mut Counts, b: Body, why: &str) {
    *counts
        .invalid
        .entry(format!("{}: {why}", b.name()))
        .or_default() += 1;
}

fn tally(counts: &mut Counts, skipped: impl Iterator<Item = SkipReason>) {
    for s in skipped {
        match s {
            SkipReason::Unpaired(b) => counts.unpaired[b as usize] += 1,
            SkipReason::OutOfOrder(b) => counts.out_of_order[b as usize] += 1,
            // Refused before pairing: counted with the refused samples, by reason.
            SkipReason::Duplicate(b) => refused(counts, b, "duplicate stamp"),
            SkipReason::ZeroStamp(b) => refused(counts, b, "zero stamp"),
            SkipReason::FrameIdTooLong(b) => refused(counts, b, "frame_id too long"),
            SkipReason::OutsideWorkspace(b) => refused(counts, b, OUTSIDE_WORKSPACE),
            SkipReason::QueueFull(b) => counts.unpaired[b as usize] += 1,
            SkipReason::ClockStep(_) => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Preset, Session, SimOptions, TRACKING_FRAME};
    use nalgebra::Vector3;

    /// The session's tracked poses as three bag streams, log time = stamp.
    fn streams(session: &Session) -> [Vec<TimedPose>; 3] {
        let mut out: [Vec<TimedPose>; 3] = Default::default();
        for s in session.samples() {
            for (stream, b) in out.iter_mut().zip(s.tracked) {
                let (t, q) = (b.translation.vector, b.rotation);
                stream.push(TimedPose {
                    log_time_ns: s.stamp_ns as u64,
                    stamp_ns: s.stamp_ns,
                    frame_id: TRACKING_FRAME.into(),
                    position: [t.x, t.y, t.z],
                    orientation: [q.i, q.j, q.k, q.w],
                });
            }
        }
        out
    }

    fn replay(config: &LegConfig, s: &[Vec<TimedPose>; 3]) -> Replay {
        let m = config.measurer().unwrap();
        run(config, &m, [&s[0], &s[1], &s[2]], |_| {})
    }

    fn position(p: &TimedPose) -> Vector3<f64> {
        Vector3::from(p.position)
    }

    fn rigid(p: &TimedPose) -> RigidPose {
        RigidPose::from_parts("", p.position, p.orientation).unwrap()
    }

    #[test]
    fn replay_refuses_implausible_samples_by_reason_and_keeps_the_rest() {
        for preset in Preset::ALL {
            let session = Session::new(SimOptions {
                duration: 1.0,
                ..preset.options()
            })
            .unwrap();
            let config = session.config();
            let clean = streams(&session);
            let n = clean[0].len();
            // The simulated patients' lengths match their configs: nothing refused.
            let base = replay(config, &clean);
            assert_eq!(base.rows.len(), n, "{preset:?}");
            assert!(base.counts.invalid.is_empty(), "{:?}", base.counts.invalid);

            let mut bad = clean.clone();
            for stream in bad.iter_mut() {
                stream[10].position = [1e300, 0.0, -1e300];
            }
            bad[2][20].position[1] += 1e15;
            // The femur body 30 mm along hip center → condyle center, and the tibia body
            // 30 mm along condyle center → ankle center: each segment 30 mm longer.
            let c = &config.calibration;
            let along = |from: Vector3<f64>, to: Vector3<f64>| 0.030 * (to - from).normalize();
            let (p, f) = (rigid(&bad[0][30]), rigid(&bad[1][30]));
            let shift = along(p.point(&c.hip_center), f.point(&c.condyle_center));
            bad[1][30].position = (position(&bad[1][30]) + shift).into();
            let (f, t) = (rigid(&bad[1][40]), rigid(&bad[2][40]));
            let shift = along(f.point(&c.condyle_center), t.point(&c.ankle_center));
            bad[2][40].position = (position(&bad[2][40]) + shift).into();

            let r = replay(config, &bad);
            let refused: Vec<i64> = [10, 20, 30, 40].map(|i| clean[0][i].stamp_ns).into();
            assert_eq!(r.rows.len(), n - 4, "{:?}", r.counts.invalid);
            assert!(r.rows.iter().all(|row| !refused.contains(&row.stamp_ns)));
            let count = |key: &str| r.counts.invalid.get(key).copied().unwrap_or(0);
            let far = |b: &str| format!("{b}: {OUTSIDE_WORKSPACE}");
            assert_eq!(count(&far("pelvis")), 1);
            assert_eq!(count(&far("femur")), 1);
            assert_eq!(count(&far("tibia")), 2);
            let femur = r
                .counts
                .invalid
                .keys()
                .find(|k| k.starts_with("femur length"));
            let tibia = r
                .counts
                .invalid
                .keys()
                .find(|k| k.starts_with("tibia length"));
            assert_eq!(femur.map(|k| count(k)), Some(1), "{:?}", r.counts.invalid);
            assert_eq!(tibia.map(|k| count(k)), Some(1), "{:?}", r.counts.invalid);
            assert_eq!(r.counts.invalid.len(), 5, "{:?}", r.counts.invalid);
            // Instant 20's pelvis and femur lost their tibia.
            assert_eq!(r.counts.unpaired, [1, 1, 0]);
            // What was measured is what the clean replay measured.
            let same = base
                .rows
                .iter()
                .filter(|row| !refused.contains(&row.stamp_ns));
            for (a, b) in same.zip(&r.rows) {
                assert_eq!(a.m, b.m);
            }
        }
    }
}
