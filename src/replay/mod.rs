//! Offline replay: tracking topics of a bag → one [`Measurement`] per paired sample →
//! `errors.csv`, `summary.json` and the paper's figures. The same pairing and
//! measurement code the live node uses, run over a whole session at once.

pub mod csv;
pub mod plots;
pub mod summary;

use std::collections::BTreeMap;

use crate::bag::TimedPose;
use crate::config::LegConfig;
use crate::measure::{Body, Measurement, Measurer, Pairer, RigidPose, SkipReason};

/// One paired, measured sample.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    /// Bag (log) time of the pelvis pose, s.
    pub t: f64,
    /// Header stamp of the pelvis pose, ns: the sample's identity across replays.
    pub stamp_ns: i64,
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
    let mut pairer: Pairer<usize> = Pairer::new(config.tracking.pairing_tolerance);
    let mut rows = Vec::with_capacity(streams[0].len());
    let (mut paired, mut skipped) = (Vec::new(), Vec::new());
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
        pairer.push(
            Body::ALL[b],
            pose.stamp_ns,
            next[b],
            &mut paired,
            &mut skipped,
        );
        next[b] += 1;
        consumed += 1;
        if consumed % 4096 == 0 || consumed == total {
            progress(consumed);
        }
        for p in paired.drain(..) {
            let [i, j, k] = p.items;
            let get = |body: usize, idx: usize| {
                let s = &streams[body][idx];
                RigidPose::from_parts(Body::ALL[body].name(), s.position, s.orientation)
            };
            let result = get(0, i).and_then(|pelvis| {
                let femur = get(1, j)?;
                let tibia = get(2, k)?;
                measurer.measure(&pelvis, &femur, &tibia)
            });
            match result {
                Ok(m) => rows.push(Row {
                    t: streams[0][i].log_time_ns as f64 * 1e-9,
                    stamp_ns: p.stamp_ns,
                    m,
                }),
                Err(e) => *counts.invalid.entry(e.to_string()).or_default() += 1,
            }
        }
        tally(&mut counts, skipped.drain(..));
    }
    pairer.finish(&mut skipped);
    tally(&mut counts, skipped.drain(..));
    Replay { rows, counts }
}

fn tally(counts: &mut Counts, skipped: impl Iterator<Item = SkipReason>) {
    for s in skipped {
        match s {
            SkipReason::Unpaired(b) => counts.unpaired[b as usize] += 1,
            SkipReason::OutOfOrder(b) => counts.out_of_order[b as usize] += 1,
        }
    }
}
