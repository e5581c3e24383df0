//! Pairs the three tracked bodies into samples by header stamp, streaming, so the
//! offline replay and the live node share one rule: a sample is three poses whose stamps
//! lie within the tolerance of each other; a pose that cannot be paired is counted and
//! dropped, never matched to a pose from another instant.

use std::collections::VecDeque;

/// One of the three tracked rigid bodies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Body {
    /// The rigid body fixed to the pelvis.
    Pelvis,
    /// The rigid body fixed to the femur.
    Femur,
    /// The rigid body fixed to the tibia.
    Tibia,
}

impl Body {
    /// The three bodies, in the order of [`Paired::items`].
    pub const ALL: [Body; 3] = [Body::Pelvis, Body::Femur, Body::Tibia];

    /// The body's lower-case name, as in messages, logs and parameter names.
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
    /// Its stamp equals the previous pose's of the same body (a pose sent twice).
    Duplicate(Body),
    /// A zero stamp: the pose was never stamped.
    ZeroStamp(Body),
    /// Its `frame_id` is longer than [`crate::measure::MAX_FRAME_ID_LEN`].
    FrameIdTooLong(Body),
    /// The body lies farther than the workspace radius from the tracking frame's origin
    /// (see [`crate::measure::Plausibility`]).
    OutsideWorkspace(Body),
    /// Dropped unpaired, the oldest of a full queue (see [`Pairer::with_limits`]).
    QueueFull(Body),
    /// Not a dropped pose: the body's stamps stepped back for good, and its pairing
    /// restarted at this pose (its queued poses are counted `Unpaired`).
    ClockStep(Body),
}

/// Three items with (nearly) the same stamp; `stamp_ns` is the pelvis stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct Paired<T> {
    /// The pelvis item's header stamp (ns).
    pub stamp_ns: i64,
    /// Pelvis, femur and tibia items, in [`Body::ALL`] order.
    pub items: [T; 3],
}

/// Streaming pairer over items of type `T` (a pose, or an index into stored poses).
#[derive(Debug)]
pub struct Pairer<T> {
    tolerance_ns: i64,
    /// (stamp, item, the item's size as the caller counts it).
    queues: [VecDeque<(i64, T, usize)>; 3],
    last: [Option<i64>; 3],
    max_entries: usize,
    max_bytes: usize,
    bytes: usize,
}

impl<T> Pairer<T> {
    /// Unbounded queues (a caller that holds the whole stream anyway).
    pub fn new(tolerance_s: f64) -> Self {
        Self::with_limits(tolerance_s, usize::MAX, usize::MAX)
    }

    /// At most `max_entries` poses queued per body and `max_bytes` (the sizes given to
    /// [`push_sized`](Self::push_sized)) in all; a pose that does not fit drops the
    /// oldest of its own queue first, then the oldest of the longest one.
    pub fn with_limits(tolerance_s: f64, max_entries: usize, max_bytes: usize) -> Self {
        Self {
            tolerance_ns: (tolerance_s * 1e9).round() as i64,
            queues: [VecDeque::new(), VecDeque::new(), VecDeque::new()],
            last: [None; 3],
            max_entries: max_entries.max(1),
            max_bytes,
            bytes: 0,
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
        self.push_sized(body, stamp_ns, item, 0, paired, skipped);
    }

    /// [`push`](Self::push) of an item of `size` bytes, against the byte limit.
    pub fn push_sized(
        &mut self,
        body: Body,
        stamp_ns: i64,
        item: T,
        size: usize,
        paired: &mut Vec<Paired<T>>,
        skipped: &mut Vec<SkipReason>,
    ) {
        let b = body as usize;
        if self.last[b].is_some_and(|last| stamp_ns <= last) {
            skipped.push(SkipReason::OutOfOrder(body));
            return;
        }
        self.last[b] = Some(stamp_ns);
        while self.queues[b].len() >= self.max_entries {
            self.pop(b);
            skipped.push(SkipReason::QueueFull(body));
        }
        while self.bytes.saturating_add(size) > self.max_bytes {
            let longest = (0..3).max_by_key(|i| (self.queues[*i].len(), *i == b));
            match longest.filter(|i| !self.queues[*i].is_empty()) {
                Some(i) => {
                    self.pop(i);
                    skipped.push(SkipReason::QueueFull(Body::ALL[i]));
                }
                None => break,
            }
        }
        self.bytes += size;
        self.queues[b].push_back((stamp_ns, item, size));
        self.drain(paired, skipped);
    }

    fn pop(&mut self, i: usize) -> Option<(i64, T)> {
        let (stamp, item, size) = self.queues[i].pop_front()?;
        self.bytes -= size;
        Some((stamp, item))
    }

    /// The body's stamps start again: its queued poses are unpaired, and its next stamp
    /// may be anything.
    pub fn restart(&mut self, body: Body, skipped: &mut Vec<SkipReason>) {
        let b = body as usize;
        while self.pop(b).is_some() {
            skipped.push(SkipReason::Unpaired(body));
        }
        self.last[b] = None;
    }

    /// Bytes queued (the sizes given to [`push_sized`](Self::push_sized)).
    pub fn queued_bytes(&self) -> usize {
        self.bytes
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
                let (Some(p), Some(f), Some(t)) = (self.pop(0), self.pop(1), self.pop(2)) else {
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
                    self.pop(i);
                    skipped.push(SkipReason::Unpaired(*body));
                }
            }
        }
    }

    /// Ends the stream: whatever is still waiting is unpaired.
    pub fn finish(&mut self, skipped: &mut Vec<SkipReason>) {
        for (i, body) in Body::ALL.iter().enumerate() {
            while self.pop(i).is_some() {
                skipped.push(SkipReason::Unpaired(*body));
            }
        }
    }

    /// Poses waiting for partners (bounded by the tracker's rate times the tolerance,
    /// plus one body's worth if another stops, and by the limits).
    pub fn pending(&self) -> usize {
        self.queues.iter().map(VecDeque::len).sum()
    }

    /// Drops poses older than `stamp_ns` (for a live node whose tracker went quiet).
    pub fn drop_older_than(&mut self, stamp_ns: i64, skipped: &mut Vec<SkipReason>) {
        for (i, body) in Body::ALL.iter().enumerate() {
            while self.queues[i]
                .front()
                .is_some_and(|(s, _, _)| *s < stamp_ns)
            {
                self.pop(i);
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
