//! The live tracking state, without ROS: the one measurement pipeline of
//! [`crate::measure::Sampler`] (the offline replay's, so a bag played in real time gives
//! the replay's samples), plus what only a live stream has: arrival times, staleness, and
//! the latest pelvis pose for foot targets in the tracker's frame.
//!
//! Staleness is judged by arrival time (a monotonic clock), not header stamps: a bag
//! played back keeps its recorded stamps, and the tracker's clock need not be ours.
//!
//! For the same reason a stamp is judged against its arrival only relative to the
//! stream: a pose's offset (stamp minus arrival) is compared with the offsets the three
//! bodies have shown lately, and one more than [`MAX_STAMP_JUMP`] ahead or behind their
//! median is refused (a future or past stamp), so one wild stamp costs only its own pose
//! and a body whose clock disagrees with the other two is refused while it does. When
//! the others follow a body's jump (the tracker's clock stepped), the majority moves with
//! it, and each body's pairing restarts at its first pose on the new clock.

use std::time::{Duration, Instant};

use nalgebra::Vector3;

use crate::measure::{
    Body, Implausible, Measurer, Outcome, Plausibility, RigidPose, Sampler, SkipReason,
    TrackedPose, OUTSIDE_WORKSPACE,
};
use crate::model::Anatomical;

/// A measured sample, ready to publish (its tags are the poses' arrival times).
pub type Sample = crate::measure::Sample<Instant>;

/// Largest jump of a pose's offset (header stamp minus arrival) from what the bodies
/// showed lately. Far above arrival jitter (well under 10 ms on one host or a LAN) and
/// the node's own hiccups, below the smallest clock step worth catching (1 s).
pub const MAX_STAMP_JUMP: Duration = Duration::from_millis(500);

/// How long `/diagnostics` stays WARN after a time fault or a malformed message: one
/// period of the default `diagnostics_period`, so a monitor that only reads the periodic
/// status still sees a fault that lasted a single pose.
pub const FAULT_WARN_FOR: Duration = Duration::from_secs(1);

/// Counters for diagnostics.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackingCounts {
    /// Samples measured.
    pub measured: u64,
    /// Paired samples refused by validation, the frame check or the measurement.
    pub rejected: u64,
    /// Poses dropped without partners within the pairing tolerance.
    pub unpaired: u64,
    /// Poses whose stamp was behind the body's previous one.
    pub out_of_order: u64,
    /// Poses stamped more than [`MAX_STAMP_JUMP`] ahead of the tracker's clock.
    pub future_stamps: u64,
    /// Poses stamped more than [`MAX_STAMP_JUMP`] behind the tracker's clock.
    pub past_stamps: u64,
    /// Poses with a zero stamp (never stamped).
    pub zero_stamps: u64,
    /// Poses stamped the same as the body's previous one (sent twice).
    pub duplicate_stamps: u64,
    /// Times the stamps of a body stepped and its pairing restarted.
    pub clock_steps: u64,
    /// Poses whose `frame_id` is longer than [`crate::measure::MAX_FRAME_ID_LEN`].
    pub frame_id_too_long: u64,
    /// Poses dropped, oldest first, from a full pairing queue.
    pub queue_full: u64,
    /// Poses farther than `tracking.workspace_radius` from the tracking frame's origin.
    pub outside_workspace: u64,
    /// Samples whose bodies imply a femur length off `patient.femur_length` by more than
    /// `tracking.max_length_mismatch`.
    pub femur_length_mismatch: u64,
    /// Likewise for the tibia and `patient.tibia_length`.
    pub tibia_length_mismatch: u64,
    /// Messages on each tracking topic that did not decode (pelvis, femur, tibia).
    pub malformed: [u64; 3],
    /// The latest time fault or malformed message ("" before any).
    pub last_fault: String,
    /// Paired samples refused because a pose in them had arrived too long ago.
    pub stale_samples: u64,
    /// Times the tracking went from fresh to stale.
    pub stale_events: u64,
    /// The reason the last refused sample gave ("" before any).
    pub last_rejection: String,
}

/// The tracking path's state: the sampler of the three bodies, their arrivals and stamps
/// (staleness, time faults), the latest pelvis pose and the counters.
#[derive(Debug)]
pub struct TrackingState {
    timeout: Duration,
    sampler: Sampler<Instant>,
    last_arrival: [Option<Instant>; 3],
    last_stamp: [Option<i64>; 3],
    newest_stamp: Option<i64>,
    pelvis: Option<(RigidPose, String, Instant)>,
    /// The last measured foot position (W) and joint angles, and their arrival.
    measured_foot_w: Option<(Vector3<f64>, Anatomical, Instant)>,
    was_stale: bool,
    /// The last event was a refused pose or sample (cleared by the next good sample).
    pub last_invalid: bool,
    /// Counters for `/diagnostics`.
    pub counts: TrackingCounts,
    outcomes: Vec<Outcome<Instant>>,
    skipped: Vec<SkipReason>,
    /// Offsets are measured from the first arrival.
    base: Option<Instant>,
    /// Per body: the offset (ns) of the last pose seen, and of the last accepted, with
    /// their arrivals.
    seen: [Option<(i64, Instant)>; 3],
    good: [Option<(i64, Instant)>; 3],
    /// The offset the last clock step moved to, and when.
    last_step: Option<(i64, Instant)>,
    last_fault_at: Option<Instant>,
    /// Faults since the last [`take_faults`](Self::take_faults): (kind, what).
    faults: Vec<(&'static str, String)>,
}

/// The diagnostics key of each refusal (also the key its log line is throttled by).
fn fault_kind(s: &SkipReason) -> Option<(&'static str, Body, &'static str)> {
    Some(match *s {
        SkipReason::OutOfOrder(b) => ("out_of_order", b, "stamp behind its previous one"),
        SkipReason::Duplicate(b) => ("duplicate_stamps", b, "stamp equal to its previous one"),
        SkipReason::ZeroStamp(b) => ("zero_stamps", b, "zero stamp (not stamped)"),
        SkipReason::FrameIdTooLong(b) => ("frame_id_too_long", b, "frame_id longer than 256 bytes"),
        SkipReason::QueueFull(b) => ("queue_full", b, "pairing queue full, oldest pose dropped"),
        SkipReason::ClockStep(b) => ("clock_steps", b, "stamps stepped back, pairing restarted"),
        SkipReason::OutsideWorkspace(b) => ("outside_workspace", b, OUTSIDE_WORKSPACE),
        SkipReason::Unpaired(_) => return None,
    })
}

impl TrackingState {
    /// No pose seen yet: bodies pair within `pairing_tolerance_s` (s), judged by `rules`,
    /// and go stale `timeout_s` (s) after their last pose.
    pub fn new(pairing_tolerance_s: f64, rules: Plausibility, timeout_s: f64) -> Self {
        Self {
            timeout: Duration::from_secs_f64(timeout_s.max(0.0)),
            sampler: Sampler::new(pairing_tolerance_s, rules),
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
            base: None,
            seen: [None; 3],
            good: [None; 3],
            last_step: None,
            last_fault_at: None,
            faults: Vec::new(),
        }
    }

    /// A time fault or malformed message happened within [`FAULT_WARN_FOR`].
    pub fn fault_active(&self, now: Instant) -> bool {
        self.last_fault_at
            .is_some_and(|t| now.saturating_duration_since(t) < FAULT_WARN_FOR)
    }

    /// The faults since the last call, (kind, what), for logging.
    pub fn take_faults(&mut self) -> Vec<(&'static str, String)> {
        std::mem::take(&mut self.faults)
    }

    fn fault(&mut self, kind: &'static str, what: String, now: Instant) {
        self.last_fault_at = Some(now);
        self.counts.last_fault.clone_from(&what);
        self.faults.push((kind, what));
    }

    /// A message on `body`'s topic that did not decode.
    pub fn malformed(&mut self, body: Body, why: &str, now: Instant) {
        self.counts.malformed[body as usize] += 1;
        self.fault(
            "malformed",
            format!("{}: malformed message: {why}", body.name()),
            now,
        );
    }

    /// Signed nanoseconds from the first arrival to `t`.
    fn arrival_ns(&mut self, t: Instant) -> i64 {
        let base = *self.base.get_or_insert(t);
        match t.checked_duration_since(base) {
            Some(d) => i64::try_from(d.as_nanos()).unwrap_or(i64::MAX),
            None => -i64::try_from(base.duration_since(t).as_nanos()).unwrap_or(i64::MAX),
        }
    }

    /// The offset a pose of body `b` should have: the median of its own last accepted
    /// offset and the other bodies' last seen ones, among those still fresh. With two
    /// that disagree, the body's own wins (no majority). Without its own (its first pose,
    /// or it is stale), the other two if they agree; else none: the pose defines its
    /// body's clock.
    fn reference(&self, b: usize, now: Instant) -> Option<i64> {
        let fresh = |v: Option<(i64, Instant)>| {
            v.filter(|(_, at)| self.fresh(Some(*at), now))
                .map(|(o, _)| o)
        };
        let own = fresh(self.good[b]);
        let others = (fresh(self.seen[(b + 1) % 3]), fresh(self.seen[(b + 2) % 3]));
        match (own, others) {
            (Some(own), (Some(x), Some(y))) => {
                let mut v = [own, x, y];
                v.sort_unstable();
                Some(v[1])
            }
            (Some(own), _) => Some(own),
            (None, (Some(x), Some(y)))
                if x.saturating_sub(y).unsigned_abs() <= MAX_STAMP_JUMP.as_nanos() as u64 =>
            {
                Some(x)
            }
            (None, _) => None,
        }
    }

    /// New parameters: pairing restarts (queued poses were paired under the old rule).
    pub fn reconfigure(&mut self, pairing_tolerance_s: f64, rules: Plausibility, timeout_s: f64) {
        self.timeout = Duration::from_secs_f64(timeout_s.max(0.0));
        if pairing_tolerance_s != self.sampler.tolerance() {
            self.sampler = Sampler::new(pairing_tolerance_s, rules);
            self.last_stamp = [None; 3];
        }
        self.sampler.set_plausibility(rules);
    }

    fn fresh(&self, at: Option<Instant>, now: Instant) -> bool {
        at.is_some_and(|t| now.saturating_duration_since(t) <= self.timeout)
    }

    /// Which bodies are stale now (never seen, or last pose older than the timeout).
    pub fn stale_bodies(&self, now: Instant) -> [bool; 3] {
        std::array::from_fn(|i| !self.fresh(self.last_arrival[i], now))
    }

    /// Whether any body is stale at `now`.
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

    /// The last measured foot position (W) and the joint angles measured with it, if the
    /// tracking is fresh.
    pub fn fresh_measured_foot_w(&self, now: Instant) -> Option<(Vector3<f64>, Anatomical)> {
        if self.is_stale(now) {
            return None;
        }
        self.measured_foot_w
            .filter(|(_, _, at)| self.fresh(Some(*at), now))
            .map(|(f, a, _)| (f, a))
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
                self.tally(now);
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

    fn tally(&mut self, now: Instant) {
        let skipped = std::mem::take(&mut self.skipped);
        for s in &skipped {
            let c = &mut self.counts;
            match s {
                SkipReason::Unpaired(_) => c.unpaired += 1,
                SkipReason::OutOfOrder(_) => c.out_of_order += 1,
                SkipReason::Duplicate(_) => c.duplicate_stamps += 1,
                SkipReason::ZeroStamp(_) => c.zero_stamps += 1,
                SkipReason::FrameIdTooLong(_) => c.frame_id_too_long += 1,
                SkipReason::QueueFull(_) => c.queue_full += 1,
                SkipReason::ClockStep(_) => c.clock_steps += 1,
                SkipReason::OutsideWorkspace(_) => c.outside_workspace += 1,
            }
            if let Some((kind, body, what)) = fault_kind(s) {
                self.fault(kind, format!("{}: {what}", body.name()), now);
            }
        }
        self.skipped = skipped;
        self.skipped.clear();
    }

    /// A sample refused by a length rule: counted per rule, and a fault (WARN, logged).
    fn implausible(&mut self, why: Implausible, now: Instant) {
        match why {
            Implausible::FemurLength(_) => self.counts.femur_length_mismatch += 1,
            Implausible::TibiaLength(_) => self.counts.tibia_length_mismatch += 1,
        }
        self.fault(why.kind(), why.to_string(), now);
    }

    /// One pose arrived at `at`. The samples it completed go to `out` (usually zero or
    /// one). Whether the pose itself was taken (not refused for its stamp or frame).
    pub fn push(
        &mut self,
        body: Body,
        pose: TrackedPose<Instant>,
        measurer: &Measurer,
        out: &mut Vec<Sample>,
    ) -> bool {
        let b = body as usize;
        let now = pose.tag;
        let stamp_ns = pose.stamp_ns;
        self.restart_after_pause(b, stamp_ns, now);
        if let Some(why) = self.sampler.screen(body, &pose) {
            self.skipped.push(why);
            self.tally(now);
            return false;
        }
        let offset = stamp_ns.saturating_sub(self.arrival_ns(now));
        self.seen[b] = Some((offset, now));
        if self.off_the_trackers_clock(body, offset, now) {
            return false;
        }
        self.follow_a_clock_step(body, offset, now);
        self.good[b] = Some((offset, now));
        let timeout = self.timeout;
        let fresh = |tags: &[Instant; 3]| {
            tags.iter()
                .all(|t| now.saturating_duration_since(*t) <= timeout)
        };
        let pelvis = (body == Body::Pelvis).then(|| {
            (
                RigidPose::from_parts("pelvis", pose.position, pose.orientation),
                pose.frame_id.clone(),
            )
        });
        let accepted = self.sampler.push(
            body,
            pose,
            measurer,
            fresh,
            &mut self.outcomes,
            &mut self.skipped,
        );
        self.tally(now);
        if accepted {
            self.last_arrival[b] = Some(now);
            self.last_stamp[b] = Some(stamp_ns);
            self.newest_stamp = Some(self.newest_stamp.map_or(stamp_ns, |n| n.max(stamp_ns)));
            if let Some((p, frame)) = pelvis {
                self.pelvis = p.ok().map(|p| (p, frame, now));
            }
        }
        self.take_outcomes(now, out);
        accepted
    }

    /// A tracker (or a bag player) that restarts after a pause starts its stamps again:
    /// pairing restarts with it instead of refusing every pose as out of order.
    fn restart_after_pause(&mut self, b: usize, stamp_ns: i64, now: Instant) {
        if !self.fresh(self.last_arrival[b], now)
            && self.last_stamp[b].is_some_and(|s| stamp_ns <= s)
        {
            self.sampler.reset();
            self.last_stamp = [None; 3];
            self.newest_stamp = None;
        }
    }

    /// A stamp more than [`MAX_STAMP_JUMP`] away from the other bodies' clock: counted, a
    /// fault, and the pose refused (`true`).
    fn off_the_trackers_clock(&mut self, body: Body, offset: i64, now: Instant) -> bool {
        let jump = MAX_STAMP_JUMP.as_nanos() as i64;
        let Some(reference) = self.reference(body as usize, now) else {
            return false;
        };
        let off_by = offset.saturating_sub(reference);
        if off_by.abs() <= jump {
            return false;
        }
        let (kind, what) = if off_by > 0 {
            self.counts.future_stamps += 1;
            ("future_stamps", "ahead of")
        } else {
            self.counts.past_stamps += 1;
            ("past_stamps", "behind")
        };
        let secs = off_by.unsigned_abs() as f64 * 1e-9;
        self.fault(
            kind,
            format!(
                "{}: stamp {secs:.3} s {what} the tracker's clock (more than {} ms)",
                body.name(),
                MAX_STAMP_JUMP.as_millis()
            ),
            now,
        );
        true
    }

    /// Accepted against the others, but away from the body's own clock: the clock stepped
    /// (counted once for all the bodies that follow it), and this body's pairing restarts
    /// at this pose.
    fn follow_a_clock_step(&mut self, body: Body, offset: i64, now: Instant) {
        let b = body as usize;
        let jump = MAX_STAMP_JUMP.as_nanos() as i64;
        let Some((own, _)) = self.good[b] else {
            return;
        };
        if offset.saturating_sub(own).abs() <= jump {
            return;
        }
        let same_step = self.last_step.is_some_and(|(o, at)| {
            offset.saturating_sub(o).abs() <= jump
                && now.saturating_duration_since(at) < FAULT_WARN_FOR
        });
        self.sampler.restart(body, &mut self.skipped);
        if !same_step {
            self.skipped.push(SkipReason::ClockStep(body));
        }
        self.last_step = Some((offset, now));
        self.last_stamp[b] = None;
    }

    /// The sampler's outcomes counted, and the measured samples to `out`.
    fn take_outcomes(&mut self, now: Instant, out: &mut Vec<Sample>) {
        // Taken out and put back, so the buffer keeps its capacity.
        let mut outcomes = std::mem::take(&mut self.outcomes);
        for o in outcomes.drain(..) {
            match o {
                Outcome::Measured(s) => {
                    self.counts.measured += 1;
                    self.last_invalid = false;
                    self.measured_foot_w =
                        Some((s.measurement.foot_measured_w, s.measurement.angles, now));
                    out.push(*s);
                }
                Outcome::Filtered => self.counts.stale_samples += 1,
                Outcome::Invalid(why) => {
                    self.counts.rejected += 1;
                    self.last_invalid = true;
                    self.counts.last_rejection = why;
                }
                Outcome::Implausible(why) => self.implausible(why, now),
            }
        }
        self.outcomes = outcomes;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::LegConfig;

    fn state() -> TrackingState {
        TrackingState::new(0.002, LegConfig::builtin().tracking.plausibility(), 0.05)
    }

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
        let mut s = state();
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
        let mut s = state();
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
        let mut s = state();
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
        let mut s = state();
        let t0 = Instant::now();
        let late = t0 + Duration::from_millis(100);
        let mut out = Vec::new();
        s.push(Body::Pelvis, posed(1, arrival(t0, 0.0)), &m, &mut out);
        s.push(Body::Femur, posed(1, arrival(late, 0.0)), &m, &mut out);
        s.push(Body::Tibia, posed(1, arrival(late, -0.453)), &m, &mut out);
        assert!(out.is_empty());
        assert_eq!(s.counts.stale_samples, 1);
    }

    const MS: i64 = 1_000_000;
    /// Stamps far from zero (1000 s); the tracker's clock is not ours.
    const S0: i64 = 1_000_000 * MS;

    /// One instant of a 125 Hz tracker: the three bodies at `stamps`, all arriving at
    /// `at`, with a staleness check after each pose as the node does. Samples measured.
    fn instant(s: &mut TrackingState, m: &Measurer, stamps: [i64; 3], at: Instant) -> usize {
        let mut out = Vec::new();
        for (b, (st, z)) in Body::ALL.iter().zip(stamps.iter().zip([0.0, 0.0, -0.453])) {
            s.push(*b, posed(*st, arrival(at, z)), m, &mut out);
            s.tick(at);
        }
        out.len()
    }

    fn run(
        s: &mut TrackingState,
        stamps: impl Fn(i64) -> [i64; 3],
        ks: std::ops::Range<i64>,
        t0: Instant,
    ) -> usize {
        let m = LegConfig::builtin().measurer().unwrap();
        ks.map(|k| {
            let at = t0 + Duration::from_millis(8 * k as u64);
            instant(s, &m, stamps(k), at)
        })
        .sum()
    }

    fn on_time(k: i64) -> [i64; 3] {
        [S0 + 8 * MS * k; 3]
    }

    #[test]
    fn one_far_future_stamp_is_dropped_and_the_stream_goes_on() {
        // Instant 3's pelvis stamped 2^31 s: only that sample is lost (10 of 11).
        let mut s = state();
        let t0 = Instant::now();
        let future = (1i64 << 31) * 1_000_000_000;
        let stamps = |k| {
            let mut st = on_time(k);
            if k == 3 {
                st[0] = future;
            }
            st
        };
        assert_eq!(run(&mut s, stamps, 0..11, t0), 10);
        assert_eq!(s.counts.future_stamps, 1);
        assert_eq!(s.counts.out_of_order, 0);
        assert!(
            s.counts.last_fault.starts_with("pelvis: stamp"),
            "{}",
            s.counts.last_fault
        );
        let later = t0 + Duration::from_millis(80);
        assert!(s.fault_active(later));
        assert!(!s.fault_active(t0 + Duration::from_millis(24) + FAULT_WARN_FOR));
        assert_eq!(s.counts.stale_events, 0);
    }

    #[test]
    fn a_backwards_clock_step_is_followed_after_two_poses() {
        // From instant 5 every stamp is 1 s earlier. Pelvis 5 and femur 5 are behind the
        // other bodies; tibia 5 agrees with them and restarts its pairing (one clock
        // step), pelvis and femur 6 follow; instant 6 pairs: 5 + 6 samples of 12.
        let mut s = state();
        let t0 = Instant::now();
        let stamps = |k| {
            let st = S0 + 8 * MS * k - if k >= 5 { 1000 * MS } else { 0 };
            [st; 3]
        };
        assert_eq!(run(&mut s, stamps, 0..12, t0), 11);
        assert_eq!(s.counts.past_stamps, 2);
        assert_eq!(s.counts.clock_steps, 1);
        assert_eq!(s.counts.out_of_order, 0);
        // Tibia 5 went unpaired (its partners were refused).
        assert_eq!(s.counts.unpaired, 1);
        assert_eq!(s.counts.stale_events, 0);
    }

    #[test]
    fn zero_and_repeated_stamps_are_counted_and_do_not_block() {
        // Instants 0..3 unstamped, then stamped; instant 6 is sent twice.
        let m = LegConfig::builtin().measurer().unwrap();
        let mut s = state();
        let t0 = Instant::now();
        let at = |k: u64| t0 + Duration::from_millis(8 * k);
        let mut measured = 0;
        for k in 0..3 {
            measured += instant(&mut s, &m, [0; 3], at(k));
        }
        for k in 3..10 {
            measured += instant(&mut s, &m, on_time(k as i64), at(k));
            if k == 6 {
                measured += instant(&mut s, &m, on_time(6), at(k));
            }
        }
        assert_eq!(measured, 7);
        assert_eq!(s.counts.zero_stamps, 9);
        assert_eq!(s.counts.duplicate_stamps, 3);
        assert_eq!(s.counts.out_of_order, 0);
    }

    #[test]
    fn a_pelvis_stream_far_ahead_is_refused_while_it_is() {
        // Pelvis 1000 s ahead for instants 5..2005: every one refused as future; femur
        // and tibia keep arriving and their queues stay at a tracking_timeout's worth
        // (the pelvis is stale: nothing usable came). Back in step, instant 2005 pairs.
        let mut s = state();
        let t0 = Instant::now();
        let stamps = |k| {
            let mut st = on_time(k);
            if (5..2005).contains(&k) {
                st[0] += 1000 * 1000 * MS;
            }
            st
        };
        assert_eq!(run(&mut s, stamps, 0..1000, t0), 5);
        assert!(s.sampler.pending() <= 2 * 8, "{}", s.sampler.pending());
        assert!(s.stale_bodies(t0 + Duration::from_millis(8 * 999)) == [true, false, false]);
        assert_eq!(run(&mut s, stamps, 1000..2011, t0), 6);
        assert_eq!(s.counts.future_stamps, 2000);
        assert_eq!(s.counts.queue_full, 0);
        assert!(
            s.counts.last_fault.contains("ahead of"),
            "{}",
            s.counts.last_fault
        );
    }

    #[test]
    fn a_malformed_message_is_counted_per_body_and_warns() {
        let mut s = state();
        let t0 = Instant::now();
        s.malformed(Body::Femur, "Eof", t0);
        s.malformed(Body::Femur, "Eof", t0);
        assert_eq!(s.counts.malformed, [0, 2, 0]);
        assert!(s.fault_active(t0));
        assert_eq!(s.take_faults().len(), 2);
        assert!(s.take_faults().is_empty());
    }
}
