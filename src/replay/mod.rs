//! Offline replay: tracking topics of a bag → one [`Measurement`] per paired sample →
//! `errors.csv`, `summary.json` and the paper's figures. The same pairing and
//! measurement code the live node uses, run over a whole session at once.

pub mod csv;
pub mod plots;
pub mod summary;

use std::collections::BTreeMap;

use crate::bag::TimedPose;
use crate::config::LegConfig;
use crate::measure::{
    Body, Measurement, Measurer, Outcome, RigidPose, Sampler, SkipReason, TrackedPose,
};

/// One paired, measured sample.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    /// Bag (log) time of the pelvis pose, s.
    pub t: f64,
    /// Header stamp of the pelvis pose, ns: the sample's identity across replays.
    pub stamp_ns: i64,
    /// The pelvis and femur bodies' poses (what a functional hip-centre fit needs).
    pub pelvis: RigidPose,
    pub femur: RigidPose,
    pub m: Measurement,
}

/// What happened to every pose in the bag.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Counts {
    pub messages: [usize; 3],
    pub unpaired: [usize; 3],
    pub out_of_order: [usize; 3],
    /// Paired samples refused by validation or measurement, by reason.
    pub invalid: BTreeMap<String, usize>,
}

pub struct Replay {
    pub rows: Vec<Row>,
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
    let mut sampler: Sampler<u64> = Sampler::new(config.tracking.pairing_tolerance);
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
            SkipReason::QueueFull(b) => counts.unpaired[b as usize] += 1,
            SkipReason::ClockStep(_) => {}
        }
    }
}
