//! Pairs the three tracked bodies into samples by header stamp, streaming, so the
//! offline replay and the live node share one rule: a sample is three poses whose stamps
//! lie within the tolerance of each other; a pose that cannot be paired is counted and
//! dropped, never matched to a pose from another instant.

use std::collections::VecDeque;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Body {
    Pelvis,
    Femur,
    Tibia,
}

impl Body {
    pub const ALL: [Body; 3] = [Body::Pelvis, Body::Femur, Body::Tibia];

    pub fn name(self) -> &'static str {
        match self {
            Body::Pelvis => "pelvis",
            Body::Femur => "femur",
            Body::Tibia => "tibia",
        }
    }
}

/// Why a pose was dropped by the pairer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkipReason {
    /// No pose of the other bodies within the tolerance of its stamp.
    Unpaired(Body),
    /// Its stamp was not after the previous pose of the same body.
    OutOfOrder(Body),
}

/// Three items with (nearly) the same stamp; `stamp_ns` is the pelvis stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct Paired<T> {
    pub stamp_ns: i64,
    pub items: [T; 3],
}

/// Streaming pairer over items of type `T` (a pose, or an index into stored poses).
#[derive(Debug)]
pub struct Pairer<T> {
    tolerance_ns: i64,
    queues: [VecDeque<(i64, T)>; 3],
    last: [Option<i64>; 3],
}

impl<T> Pairer<T> {
    pub fn new(tolerance_s: f64) -> Self {
        Self {
            tolerance_ns: (tolerance_s * 1e9).round() as i64,
            queues: [VecDeque::new(), VecDeque::new(), VecDeque::new()],
            last: [None; 3],
        }
    }

    /// Adds one pose; returns the samples it completes and what it made unpairable.
    pub fn push(
        &mut self,
        body: Body,
        stamp_ns: i64,
        item: T,
        paired: &mut Vec<Paired<T>>,
        skipped: &mut Vec<SkipReason>,
    ) {
        let b = body as usize;
        if self.last[b].is_some_and(|last| stamp_ns <= last) {
            skipped.push(SkipReason::OutOfOrder(body));
            return;
        }
        self.last[b] = Some(stamp_ns);
        self.queues[b].push_back((stamp_ns, item));
        self.drain(paired, skipped);
    }

    fn drain(&mut self, paired: &mut Vec<Paired<T>>, skipped: &mut Vec<SkipReason>) {
        loop {
            let heads: Option<[i64; 3]> = (|| {
                Some([
                    self.queues[0].front()?.0,
                    self.queues[1].front()?.0,
                    self.queues[2].front()?.0,
                ])
            })();
            let Some(heads) = heads else { return };
            let newest = heads.iter().copied().max().unwrap_or(i64::MIN);
            let oldest = heads.iter().copied().min().unwrap_or(i64::MIN);
            if newest - oldest <= self.tolerance_ns {
                let (Some(p), Some(f), Some(t)) = (
                    self.queues[0].pop_front(),
                    self.queues[1].pop_front(),
                    self.queues[2].pop_front(),
                ) else {
                    return;
                };
                paired.push(Paired {
                    stamp_ns: p.0,
                    items: [p.1, f.1, t.1],
                });
                continue;
            }
            // The oldest head can never pair: every later pose of the others is newer still.
            for (i, body) in Body::ALL.iter().enumerate() {
                if heads[i] < newest - self.tolerance_ns {
                    self.queues[i].pop_front();
                    skipped.push(SkipReason::Unpaired(*body));
                }
            }
        }
    }

    /// Ends the stream: whatever is still waiting is unpaired.
    pub fn finish(&mut self, skipped: &mut Vec<SkipReason>) {
        for (i, body) in Body::ALL.iter().enumerate() {
            for _ in self.queues[i].drain(..) {
                skipped.push(SkipReason::Unpaired(*body));
            }
        }
    }

    /// Poses waiting for partners (bounded by the tracker's rate times the tolerance,
    /// plus one body's worth if another stops).
    pub fn pending(&self) -> usize {
        self.queues.iter().map(VecDeque::len).sum()
    }

    /// Drops poses older than `stamp_ns` (for a live node whose tracker went quiet).
    pub fn drop_older_than(&mut self, stamp_ns: i64, skipped: &mut Vec<SkipReason>) {
        for (i, body) in Body::ALL.iter().enumerate() {
            while self.queues[i].front().is_some_and(|(s, _)| *s < stamp_ns) {
                self.queues[i].pop_front();
                skipped.push(SkipReason::Unpaired(*body));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(events: &[(Body, i64)], tol: f64) -> (Vec<[usize; 3]>, Vec<SkipReason>) {
        let mut p = Pairer::new(tol);
        let (mut paired, mut skipped) = (Vec::new(), Vec::new());
        for (i, (b, s)) in events.iter().enumerate() {
            p.push(*b, *s, i, &mut paired, &mut skipped);
        }
        p.finish(&mut skipped);
        (paired.into_iter().map(|p| p.items).collect(), skipped)
    }

    use Body::{Femur as F, Pelvis as P, Tibia as T};

    #[test]
    fn equal_stamps_pair() {
        let (paired, skipped) = run(&[(P, 10), (F, 10), (T, 10), (T, 20), (P, 20), (F, 20)], 0.0);
        assert_eq!(paired, vec![[0, 1, 2], [4, 5, 3]]);
        assert!(skipped.is_empty());
    }

    #[test]
    fn a_missing_body_drops_only_that_instant() {
        // Femur sample at 20 ms lost: pelvis and tibia at 20 ms are skipped, 30 ms pairs.
        let ms = 1_000_000;
        let ev = [
            (P, 10 * ms),
            (F, 10 * ms),
            (T, 10 * ms),
            (P, 20 * ms),
            (T, 20 * ms),
            (P, 30 * ms),
            (F, 30 * ms),
            (T, 30 * ms),
        ];
        let (paired, skipped) = run(&ev, 0.002);
        assert_eq!(paired.len(), 2);
        assert_eq!(paired[1], [5, 6, 7]);
        assert_eq!(
            skipped,
            vec![SkipReason::Unpaired(P), SkipReason::Unpaired(T)]
        );
    }

    #[test]
    fn stamps_within_tolerance_pair_and_beyond_do_not() {
        let us = 1_000;
        let (paired, _) = run(&[(P, 0), (F, 1500 * us), (T, 1900 * us)], 0.002);
        assert_eq!(paired.len(), 1);
        let (paired, skipped) = run(&[(P, 0), (F, 1500 * us), (T, 2100 * us)], 0.002);
        assert!(paired.is_empty());
        assert_eq!(skipped.len(), 3);
    }

    #[test]
    fn out_of_order_poses_are_skipped() {
        let (paired, skipped) = run(&[(P, 10), (P, 5), (F, 10), (T, 10)], 0.0);
        assert_eq!(paired.len(), 1);
        assert_eq!(skipped, vec![SkipReason::OutOfOrder(P)]);
    }
}
