//! The live tracking state, without ROS: the one measurement pipeline of
//! [`crate::measure::Sampler`] (the offline replay's, so a bag played in real time gives
//! the replay's samples), plus what only a live stream has: arrival times, staleness, and
//! the latest pelvis pose for foot targets in the tracker's frame.
//!
//! Staleness is judged by arrival time (a monotonic clock), not header stamps: a bag
//! played back keeps its recorded stamps, and the tracker's clock need not be ours.

use std::time::{Duration, Instant};

use nalgebra::Vector3;

use crate::measure::{Body, Measurer, Outcome, RigidPose, Sampler, SkipReason, TrackedPose};

/// A measured sample, ready to publish (its tags are the poses' arrival times).
pub type Sample = crate::measure::Sample<Instant>;

/// Counters for diagnostics.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackingCounts {
    pub measured: u64,
    pub rejected: u64,
    pub unpaired: u64,
    pub out_of_order: u64,
    /// Paired samples refused because a pose in them had arrived too long ago.
    pub stale_samples: u64,
    /// Times the tracking went from fresh to stale.
    pub stale_events: u64,
    pub last_rejection: String,
}

#[derive(Debug)]
pub struct TrackingState {
    timeout: Duration,
    sampler: Sampler<Instant>,
    last_arrival: [Option<Instant>; 3],
    last_stamp: [Option<i64>; 3],
    newest_stamp: Option<i64>,
    pelvis: Option<(RigidPose, String, Instant)>,
    measured_foot_w: Option<(Vector3<f64>, Instant)>,
    was_stale: bool,
    /// The last event was a refused pose or sample (cleared by the next good sample).
    pub last_invalid: bool,
    pub counts: TrackingCounts,
    outcomes: Vec<Outcome<Instant>>,
    skipped: Vec<SkipReason>,
}

impl TrackingState {
    pub fn new(pairing_tolerance_s: f64, timeout_s: f64) -> Self {
        Self {
            timeout: Duration::from_secs_f64(timeout_s.max(0.0)),
            sampler: Sampler::new(pairing_tolerance_s),
            last_arrival: [None; 3],
            last_stamp: [None; 3],
            newest_stamp: None,
            pelvis: None,
            measured_foot_w: None,
            was_stale: true,
            last_invalid: false,
            counts: TrackingCounts::default(),
            outcomes: Vec::new(),
            skipped: Vec::new(),
        }
    }

    /// New parameters: pairing restarts (queued poses were paired under the old rule).
    pub fn reconfigure(&mut self, pairing_tolerance_s: f64, timeout_s: f64) {
        self.timeout = Duration::from_secs_f64(timeout_s.max(0.0));
        if pairing_tolerance_s != self.sampler.tolerance() {
            self.sampler = Sampler::new(pairing_tolerance_s);
            self.last_stamp = [None; 3];
        }
    }

    fn fresh(&self, at: Option<Instant>, now: Instant) -> bool {
        at.is_some_and(|t| now.saturating_duration_since(t) <= self.timeout)
    }

    /// Which bodies are stale now (never seen, or last pose older than the timeout).
    pub fn stale_bodies(&self, now: Instant) -> [bool; 3] {
        std::array::from_fn(|i| !self.fresh(self.last_arrival[i], now))
    }

    pub fn is_stale(&self, now: Instant) -> bool {
        self.stale_bodies(now).iter().any(|s| *s)
    }

    /// The latest valid pelvis pose and its frame, if fresh.
    pub fn fresh_pelvis(&self, now: Instant) -> Option<(&RigidPose, &str)> {
        self.pelvis
            .as_ref()
            .filter(|(_, _, at)| self.fresh(Some(*at), now))
            .map(|(p, f, _)| (p, f.as_str()))
    }

    /// The last measured foot (W), if the tracking is fresh.
    pub fn fresh_measured_foot_w(&self, now: Instant) -> Option<Vector3<f64>> {
        if self.is_stale(now) {
            return None;
        }
        self.measured_foot_w
            .filter(|(_, at)| self.fresh(Some(*at), now))
            .map(|(f, _)| f)
    }

    /// When [`tick`](Self::tick) next has work: the instant the first fresh body goes
    /// stale; while stale with poses queued for a partner, one timeout later (to drop
    /// them); otherwise never (a pose's arrival is followed by a `tick` anyway). The node
    /// sleeps until then instead of polling, so a running tracker costs no timer wake-ups
    /// and a stopped one is reported stale exactly `tracking_timeout` after its last pose.
    pub fn next_check(&self, now: Instant) -> Option<Instant> {
        if !self.is_stale(now) {
            let oldest = self.last_arrival.iter().flatten().min()?;
            Some(*oldest + self.timeout + Duration::from_micros(1))
        } else if self.sampler.pending() > 0 {
            Some(now + self.timeout.max(Duration::from_millis(1)))
        } else {
            None
        }
    }

    /// Called after every pose and at [`next_check`](Self::next_check): returns
    /// `Some(stale)` when the stale/fresh state changed.
    /// While stale, poses waiting for a partner that can no longer come are dropped, so
    /// a stopped body cannot make the queues grow.
    pub fn tick(&mut self, now: Instant) -> Option<bool> {
        let stale = self.is_stale(now);
        if stale {
            if let Some(newest) = self.newest_stamp {
                let horizon = newest.saturating_sub(self.timeout.as_nanos() as i64);
                self.sampler.drop_older_than(horizon, &mut self.skipped);
                self.tally();
            }
        }
        if stale == self.was_stale {
            return None;
        }
        self.was_stale = stale;
        if stale {
            self.counts.stale_events += 1;
        }
        Some(stale)
    }

    fn tally(&mut self) {
        for s in self.skipped.drain(..) {
            match s {
                SkipReason::Unpaired(_) => self.counts.unpaired += 1,
                SkipReason::OutOfOrder(_) => self.counts.out_of_order += 1,
            }
        }
    }

    /// One pose arrived at `at`. The samples it completed go to `out` (usually zero or
    /// one).
    pub fn push(
        &mut self,
        body: Body,
        pose: TrackedPose<Instant>,
        measurer: &Measurer,
        out: &mut Vec<Sample>,
    ) {
        let b = body as usize;
        let now = pose.tag;
        let stamp_ns = pose.stamp_ns;
        // A tracker (or a bag player) that restarts after a pause starts its stamps
        // again: pairing restarts with it instead of refusing every pose as out of order.
        if !self.fresh(self.last_arrival[b], now)
            && self.last_stamp[b].is_some_and(|s| stamp_ns <= s)
        {
            self.sampler.reset();
            self.last_stamp = [None; 3];
            self.newest_stamp = None;
        }
        self.last_arrival[b] = Some(now);
        self.last_stamp[b] = Some(stamp_ns);
        self.newest_stamp = Some(self.newest_stamp.map_or(stamp_ns, |n| n.max(stamp_ns)));
        if body == Body::Pelvis {
            match RigidPose::from_parts("pelvis", pose.position, pose.orientation) {
                Ok(p) => self.pelvis = Some((p, pose.frame_id.clone(), now)),
                Err(_) => self.pelvis = None,
            }
        }
        let timeout = self.timeout;
        let fresh = |tags: &[Instant; 3]| {
            tags.iter()
                .all(|t| now.saturating_duration_since(*t) <= timeout)
        };
        self.sampler.push(
            body,
            pose,
            measurer,
            fresh,
            &mut self.outcomes,
            &mut self.skipped,
        );
        self.tally();
        for o in self.outcomes.drain(..) {
            match o {
                Outcome::Measured(s) => {
                    self.counts.measured += 1;
                    self.last_invalid = false;
                    self.measured_foot_w = Some((s.measurement.foot_measured_w, now));
                    out.push(*s);
                }
                Outcome::Filtered => self.counts.stale_samples += 1,
                Outcome::Invalid(why) => {
                    self.counts.rejected += 1;
                    self.last_invalid = true;
                    self.counts.last_rejection = why;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LegConfig;

    fn arrival(at: Instant, z: f64) -> (f64, Instant) {
        (z, at)
    }

    fn posed(stamp: i64, (z, at): (f64, Instant)) -> TrackedPose<Instant> {
        TrackedPose {
            stamp_ns: stamp,
            frame_id: "tracker".into(),
            position: [0.0, 0.0, z],
            orientation: [0.0, 0.0, 0.0, 1.0],
            tag: at,
        }
    }

    /// The default calibration puts each body frame on its segment at the straight leg.
    fn push_sample(s: &mut TrackingState, m: &Measurer, stamp: i64, at: Instant) -> Vec<Sample> {
        let mut out = Vec::new();
        s.push(Body::Pelvis, posed(stamp, arrival(at, 0.0)), m, &mut out);
        s.push(Body::Femur, posed(stamp, arrival(at, 0.0)), m, &mut out);
        s.push(Body::Tibia, posed(stamp, arrival(at, -0.453)), m, &mut out);
        out
    }

    #[test]
    fn a_paired_sample_is_measured_and_staleness_follows_arrivals() {
        let m = LegConfig::builtin().measurer().unwrap();
        let mut s = TrackingState::new(0.002, 0.05);
        let t0 = Instant::now();
        assert!(s.is_stale(t0));
        let out = push_sample(&mut s, &m, 1_000, t0);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].frame_id, "tracker");
        assert!(out[0].measurement.knee_error_norm < 1e-12);
        assert_eq!(s.tick(t0), Some(false));
        assert!(s.fresh_pelvis(t0).is_some());
        assert!(s.fresh_measured_foot_w(t0).is_some());
        let later = t0 + Duration::from_millis(60);
        assert_eq!(s.tick(later), Some(true));
        assert_eq!(s.tick(later), None);
        assert!(s.fresh_pelvis(later).is_none());
        assert_eq!(s.counts.stale_events, 1);
        // The tracker restarts with older stamps (a bag played again): pairing restarts.
        let out = push_sample(&mut s, &m, 500, later);
        assert_eq!(out.len(), 1);
        assert_eq!(s.tick(later), Some(false));
    }

    #[test]
    fn the_next_check_is_when_the_oldest_body_goes_stale() {
        let m = LegConfig::builtin().measurer().unwrap();
        let mut s = TrackingState::new(0.002, 0.05);
        let t0 = Instant::now();
        // Never seen: stale, nothing queued, nothing to wait for.
        assert_eq!(s.next_check(t0), None);
        // A lone pelvis pose waits for partners: while stale, check again to drop it.
        let mut out = Vec::new();
        s.push(Body::Pelvis, posed(1, arrival(t0, 0.0)), &m, &mut out);
        assert_eq!(s.next_check(t0), Some(t0 + Duration::from_millis(50)));
        // All three fresh, the pelvis 10 ms older than the others: it goes stale first,
        // just after 50 ms, and at that instant (not a microsecond before) tick says so.
        let t1 = t0 + Duration::from_millis(10);
        s.push(Body::Femur, posed(1, arrival(t1, 0.0)), &m, &mut out);
        s.push(Body::Tibia, posed(1, arrival(t1, -0.453)), &m, &mut out);
        assert_eq!(s.tick(t1), Some(false));
        let due = s.next_check(t1).unwrap();
        assert_eq!(
            due,
            t0 + Duration::from_millis(50) + Duration::from_micros(1)
        );
        assert_eq!(s.tick(due - Duration::from_micros(1)), None);
        assert_eq!(s.tick(due), Some(true));
    }

    #[test]
    fn invalid_poses_are_counted_not_measured() {
        let m = LegConfig::builtin().measurer().unwrap();
        let mut s = TrackingState::new(0.002, 0.05);
        let t0 = Instant::now();
        let mut out = Vec::new();
        s.push(Body::Pelvis, posed(1, arrival(t0, 0.0)), &m, &mut out);
        let mut bad = posed(1, arrival(t0, 0.0));
        bad.orientation = [0.0, 0.0, 0.0, 1.2];
        s.push(Body::Femur, bad, &m, &mut out);
        s.push(Body::Tibia, posed(1, arrival(t0, -0.453)), &m, &mut out);
        assert!(out.is_empty());
        assert_eq!(s.counts.rejected, 1);
        assert!(s.counts.last_rejection.contains("femur"));
        assert!(s.last_invalid);
    }

    #[test]
    fn a_partner_that_arrived_too_long_ago_gives_no_sample() {
        let m = LegConfig::builtin().measurer().unwrap();
        let mut s = TrackingState::new(0.002, 0.05);
        let t0 = Instant::now();
        let late = t0 + Duration::from_millis(100);
        let mut out = Vec::new();
        s.push(Body::Pelvis, posed(1, arrival(t0, 0.0)), &m, &mut out);
        s.push(Body::Femur, posed(1, arrival(late, 0.0)), &m, &mut out);
        s.push(Body::Tibia, posed(1, arrival(late, -0.453)), &m, &mut out);
        assert!(out.is_empty());
        assert_eq!(s.counts.stale_samples, 1);
    }
}
