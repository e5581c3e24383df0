//! The one measurement pipeline: tracked poses in, measured samples out. Pairing by
//! header stamp, validation of each pose, the check that the three bodies of a sample
//! are in one frame, and the measurement, in that order. The live node, the offline
//! replay and the calibration all drive this, so a bag played live and replayed offline
//! give the same samples.
//!
//! Before pairing, each pose's stamp, frame and position are screened, so one bad pose costs
//! itself and never blocks the stream: a zero stamp (never stamped), a stamp equal to
//! the body's previous one (sent twice) and a `frame_id` over [`MAX_FRAME_ID_LEN`] are
//! refused; a stamp behind the body's previous one is refused as out of order, unless
//! [`CLOCK_STEP_CONFIRM`] poses in a row are behind and increasing among themselves: the
//! body's clock stepped back, and its pairing restarts there instead of refusing every
//! pose until the old stamps are reached again. The queues are bounded
//! ([`MAX_QUEUED_POSES`], [`MAX_QUEUED_BYTES`]) so a body whose stamps run far ahead of the
//! others cannot make them grow.
//!
//! The plausibility rules of [`Plausibility`] run in the same places: a body outside the
//! workspace is refused as a pose, before it is paired (or taken as the latest pelvis by
//! a caller); segment lengths that do not match the patient refuse the paired sample
//! before it is measured.

use super::{
    Body, Implausible, Measurement, Measurer, Paired, Pairer, Plausibility, RigidPose, SkipReason,
};

/// Longest `frame_id` (bytes) a pose may have. Tracker frame names are short
/// identifiers; a longer one is a corrupt or hostile message, and it would be queued
/// and copied into every sample.
pub const MAX_FRAME_ID_LEN: usize = 256;

/// Poses a body's pairing queue holds: one second of a 1 kHz tracker, ten times what the
/// node's tracking subscription itself buffers (100). A pose that waited longer for its
/// partners will not find them.
pub const MAX_QUEUED_POSES: usize = 1024;

/// Bytes the three queues hold in all (each pose counted with its `frame_id`): three
/// full queues of poses with short frame names take about 3 × 1024 × 130 B = 400 KB,
/// so this bites only when frame names are long.
pub const MAX_QUEUED_BYTES: usize = 512 * 1024;

/// Poses of one body in a row whose stamps are behind its previous one, and increasing
/// among themselves, that make a clock step rather than a reordered pose or two.
pub const CLOCK_STEP_CONFIRM: u32 = 3;

/// One pose as it came: stamp, frame, pose, and what the caller needs back with the
/// sample (`tag`: an arrival time, a log time).
#[derive(Debug, Clone)]
pub struct TrackedPose<T> {
    /// Header stamp (ns).
    pub stamp_ns: i64,
    /// Header `frame_id`: the tracking frame the pose is in.
    pub frame_id: String,
    /// Position in the tracking frame (m).
    pub position: [f64; 3],
    /// x, y, z, w as in the message (not normalised).
    pub orientation: [f64; 4],
    /// The caller's data, returned with the sample.
    pub tag: T,
}

/// A measured sample.
#[derive(Debug, Clone)]
pub struct Sample<T> {
    /// The pelvis pose's header stamp (ns), the sample's identity.
    pub stamp_ns: i64,
    /// The tracking frame the three bodies share.
    pub frame_id: String,
    /// The pelvis pose.
    pub pelvis: RigidPose,
    /// The femur pose.
    pub femur: RigidPose,
    /// The tibia pose.
    pub tibia: RigidPose,
    /// The tags of the pelvis, femur and tibia poses.
    pub tags: [T; 3],
    /// What the pipeline computed from the three poses.
    pub measurement: Measurement,
}

/// What became of one paired sample.
#[derive(Debug, Clone)]
pub enum Outcome<T> {
    /// Measured: the sample and its measurement.
    Measured(Box<Sample<T>>),
    /// Refused by validation, the frame check or the measurement; the reason names what.
    Invalid(String),
    /// Valid poses, refused by a length rule of [`Plausibility`].
    Implausible(Implausible),
    /// Left out by the caller's filter (e.g. a pose that arrived too long ago).
    Filtered,
}

/// The pipeline of tracked poses to measured samples: screening, pairing, the frame check,
/// plausibility and measurement. `T` is the caller's tag carried with each pose.
#[derive(Debug)]
pub struct Sampler<T> {
    tolerance_s: f64,
    rules: Plausibility,
    pairer: Pairer<TrackedPose<T>>,
    paired: Vec<Paired<TrackedPose<T>>>,
    /// Per body: the last accepted stamp, and the run of poses behind it (how many, the
    /// last stamp of the run).
    last: [Option<i64>; 3],
    behind: [(u32, i64); 3],
}

fn pairer<T>(tolerance_s: f64) -> Pairer<T> {
    Pairer::with_limits(tolerance_s, MAX_QUEUED_POSES, MAX_QUEUED_BYTES)
}

impl<T: Clone> Sampler<T> {
    /// An empty sampler pairing poses whose stamps lie within `pairing_tolerance_s` (s) and
    /// judging them by `rules`.
    pub fn new(pairing_tolerance_s: f64, rules: Plausibility) -> Self {
        Self {
            tolerance_s: pairing_tolerance_s,
            rules,
            pairer: pairer(pairing_tolerance_s),
            paired: Vec::new(),
            last: [None; 3],
            behind: [(0, 0); 3],
        }
    }

    /// The pairing tolerance (s).
    pub fn tolerance(&self) -> f64 {
        self.tolerance_s
    }

    /// New plausibility thresholds, from the next pose on (queued poses stay: the rules
    /// judge each pose and sample as it is screened or measured).
    pub fn set_plausibility(&mut self, rules: Plausibility) {
        self.rules = rules;
    }

    /// Forgets every queued pose (a tracker that restarts its stamps).
    pub fn reset(&mut self) {
        self.pairer = pairer(self.tolerance_s);
        self.last = [None; 3];
        self.behind = [(0, 0); 3];
    }

    /// One body's stamps start again (its clock stepped): its queued poses are
    /// unpaired, its next stamp may be anything.
    pub fn restart(&mut self, body: Body, skipped: &mut Vec<SkipReason>) {
        let b = body as usize;
        self.pairer.restart(body, skipped);
        self.last[b] = None;
        self.behind[b] = (0, 0);
    }

    /// Poses queued for pairing, all bodies.
    pub fn pending(&self) -> usize {
        self.pairer.pending()
    }

    /// Bytes queued for pairing (poses with their `frame_id`s).
    pub fn queued_bytes(&self) -> usize {
        self.pairer.queued_bytes()
    }

    /// Why `pose` would be refused whatever its arrival (its stamp, frame and position
    /// alone), or `None`. A caller with arrival times checks this before judging the stamp against
    /// the arrival, so a zero or repeated stamp is named as such.
    pub fn screen(&self, body: Body, pose: &TrackedPose<T>) -> Option<SkipReason> {
        if pose.frame_id.len() > MAX_FRAME_ID_LEN {
            Some(SkipReason::FrameIdTooLong(body))
        } else if pose.stamp_ns == 0 {
            Some(SkipReason::ZeroStamp(body))
        } else if self.last[body as usize] == Some(pose.stamp_ns) {
            Some(SkipReason::Duplicate(body))
        } else if !self.rules.within_workspace(&pose.position) {
            Some(SkipReason::OutsideWorkspace(body))
        } else {
            None
        }
    }

    /// Drops queued poses stamped before `stamp_ns`, each counted in `skipped` as unpaired.
    pub fn drop_older_than(&mut self, stamp_ns: i64, skipped: &mut Vec<SkipReason>) {
        self.pairer.drop_older_than(stamp_ns, skipped);
    }

    /// Poses still waiting for a partner at the end of a stream.
    pub fn finish(&mut self, skipped: &mut Vec<SkipReason>) {
        self.pairer.finish(skipped);
    }

    /// One pose: the outcome of every sample it completes goes to `out` (usually none or
    /// one), poses it makes unpairable or that are refused to `skipped`. `keep` sees the
    /// three tags of a paired sample before anything is computed. `false`: the pose
    /// itself was refused (its reason is the last in `skipped`).
    pub fn push(
        &mut self,
        body: Body,
        pose: TrackedPose<T>,
        measurer: &Measurer,
        keep: impl Fn(&[T; 3]) -> bool,
        out: &mut Vec<Outcome<T>>,
        skipped: &mut Vec<SkipReason>,
    ) -> bool {
        if let Some(why) = self.screen(body, &pose) {
            skipped.push(why);
            return false;
        }
        let b = body as usize;
        let stamp = pose.stamp_ns;
        if self.last[b].is_some_and(|last| stamp < last) {
            let (n, prev) = self.behind[b];
            let n = if n > 0 && stamp > prev { n + 1 } else { 1 };
            self.behind[b] = (n, stamp);
            if n < CLOCK_STEP_CONFIRM {
                skipped.push(SkipReason::OutOfOrder(body));
                return false;
            }
            self.restart(body, skipped);
            skipped.push(SkipReason::ClockStep(body));
        }
        self.behind[b] = (0, 0);
        self.last[b] = Some(stamp);
        let size = std::mem::size_of::<(i64, TrackedPose<T>, usize)>() + pose.frame_id.capacity();
        self.pairer
            .push_sized(body, stamp, pose, size, &mut self.paired, skipped);
        for p in self.paired.drain(..) {
            let [pelvis, femur, tibia] = p.items;
            let tags = [pelvis.tag.clone(), femur.tag.clone(), tibia.tag.clone()];
            if !keep(&tags) {
                out.push(Outcome::Filtered);
                continue;
            }
            out.push(measure(
                p.stamp_ns,
                [pelvis, femur, tibia],
                tags,
                measurer,
                &self.rules,
            ));
        }
        true
    }
}

fn measure<T>(
    stamp_ns: i64,
    poses: [TrackedPose<T>; 3],
    tags: [T; 3],
    measurer: &Measurer,
    rules: &Plausibility,
) -> Outcome<T> {
    let [pelvis, femur, tibia] = poses;
    if pelvis.frame_id != femur.frame_id || pelvis.frame_id != tibia.frame_id {
        return Outcome::Invalid(format!(
            "frame_id: the bodies of one sample are in different frames (pelvis '{}', femur '{}', tibia '{}')",
            pelvis.frame_id, femur.frame_id, tibia.frame_id
        ));
    }
    let get =
        |b: Body, p: &TrackedPose<T>| RigidPose::from_parts(b.name(), p.position, p.orientation);
    let bodies = get(Body::Pelvis, &pelvis).and_then(|pp| {
        let f = get(Body::Femur, &femur)?;
        let t = get(Body::Tibia, &tibia)?;
        Ok((pp, f, t))
    });
    let result = bodies.and_then(|(pp, f, t)| {
        if let Some(why) = rules.check_lengths(&measurer.segment_lengths(&pp, &f, &t)) {
            return Ok(Err(why));
        }
        measurer.measure(&pp, &f, &t).map(|m| Ok((pp, f, t, m)))
    });
    match result {
        Ok(Err(why)) => Outcome::Implausible(why),
        Ok(Ok((pelvis_pose, femur_pose, tibia_pose, measurement))) => {
            Outcome::Measured(Box::new(Sample {
                stamp_ns,
                frame_id: pelvis.frame_id,
                pelvis: pelvis_pose,
                femur: femur_pose,
                tibia: tibia_pose,
                tags,
                measurement,
            }))
        }
        Err(e) => Outcome::Invalid(e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::Implausible;
    use crate::params::LegConfig;

    fn sampler(tolerance_s: f64) -> Sampler<u32> {
        Sampler::new(tolerance_s, LegConfig::builtin().tracking.plausibility())
    }

    fn pose(stamp: i64, frame: &str, z: f64) -> TrackedPose<u32> {
        TrackedPose {
            stamp_ns: stamp,
            frame_id: frame.into(),
            position: [0.0, 0.0, z],
            orientation: [0.0, 0.0, 0.0, 1.0],
            tag: stamp as u32,
        }
    }

    fn run(frames: [&str; 3]) -> Vec<Outcome<u32>> {
        let m = LegConfig::builtin().measurer().unwrap();
        let mut s = sampler(0.002);
        let (mut out, mut skipped) = (Vec::new(), Vec::new());
        for (b, (f, z)) in Body::ALL.iter().zip(frames.iter().zip([0.0, 0.0, -0.453])) {
            s.push(*b, pose(7, f, z), &m, |_| true, &mut out, &mut skipped);
        }
        out
    }

    #[test]
    fn a_sample_in_one_frame_is_measured() {
        let out = run(["world"; 3]);
        match &out[..] {
            [Outcome::Measured(s)] => {
                assert_eq!(s.frame_id, "world");
                assert_eq!(s.tags, [7, 7, 7]);
                // The straight leg, exactly: the model matches the measured knee.
                assert!(s.measurement.knee_error_norm < 1e-12);
            }
            o => panic!("{o:?}"),
        }
    }

    #[test]
    fn bodies_in_different_frames_are_refused_by_name() {
        let out = run(["world", "world", "optitrack"]);
        match &out[..] {
            [Outcome::Invalid(why)] => {
                assert!(
                    why.starts_with("frame_id:") && why.contains("'optitrack'"),
                    "{why}"
                )
            }
            o => panic!("{o:?}"),
        }
    }

    const MS: i64 = 1_000_000;
    /// 1000 s: stamps well away from zero.
    const T0: i64 = 1_000_000 * MS;

    /// Pushes the three bodies at each stamp (pelvis, femur, tibia, the straight leg);
    /// `pelvis_stamp` may move the pelvis stamp. Returns (measured, skips).
    fn stream(
        s: &mut Sampler<u32>,
        stamps: impl Iterator<Item = i64>,
        pelvis_stamp: impl Fn(i64) -> i64,
        frame: &str,
    ) -> (usize, Vec<SkipReason>) {
        let m = LegConfig::builtin().measurer().unwrap();
        let (mut out, mut skipped) = (Vec::new(), Vec::new());
        for t in stamps {
            for (b, (z, st)) in
                Body::ALL
                    .iter()
                    .zip([(0.0, pelvis_stamp(t)), (0.0, t), (-0.453, t)])
            {
                s.push(*b, pose(st, frame, z), &m, |_| true, &mut out, &mut skipped);
            }
        }
        let measured = out
            .iter()
            .filter(|o| matches!(o, Outcome::Measured(_)))
            .count();
        (measured, skipped)
    }

    fn count(skipped: &[SkipReason], what: SkipReason) -> usize {
        skipped.iter().filter(|s| **s == what).count()
    }

    #[test]
    fn a_clock_step_back_restarts_pairing_after_three_poses() {
        // Instants 0..=4 every 10 ms, then the clock steps back 1 s for instants 5..=14.
        // Each body refuses instants 5 and 6 (behind its last stamp) and restarts at 7:
        // 5 + 8 samples.
        let mut s = sampler(0.0005);
        let at = |k: i64| {
            if k < 5 {
                T0 + k * 10 * MS
            } else {
                T0 - 1000 * MS + k * 10 * MS
            }
        };
        let (measured, skipped) = stream(&mut s, (0..15).map(at), |t| t, "w");
        assert_eq!(measured, 13);
        for b in Body::ALL {
            assert_eq!(count(&skipped, SkipReason::OutOfOrder(b)), 2);
            assert_eq!(count(&skipped, SkipReason::ClockStep(b)), 1);
        }
        assert_eq!(skipped.len(), 9);
    }

    #[test]
    fn a_far_future_stamp_costs_three_samples_not_the_stream() {
        // Instant 3's pelvis is stamped 2^31 s. Femur and tibia 3, 4, 5 cannot pair with
        // it; pelvis 4 and 5 are behind it, 6 restarts the pelvis (the future pose goes
        // unpaired): samples 0..=2 and 6..=12.
        let mut s = sampler(0.0005);
        let future = (1i64 << 31) * 1_000_000_000;
        let (measured, skipped) = stream(
            &mut s,
            (0..13).map(|k| T0 + k * 10 * MS),
            |t| if t == T0 + 30 * MS { future } else { t },
            "w",
        );
        assert_eq!(measured, 10);
        assert_eq!(count(&skipped, SkipReason::OutOfOrder(Body::Pelvis)), 2);
        assert_eq!(count(&skipped, SkipReason::ClockStep(Body::Pelvis)), 1);
        assert_eq!(count(&skipped, SkipReason::Unpaired(Body::Pelvis)), 1);
        assert_eq!(count(&skipped, SkipReason::Unpaired(Body::Femur)), 3);
        assert_eq!(count(&skipped, SkipReason::Unpaired(Body::Tibia)), 3);
    }

    #[test]
    fn a_pelvis_far_ahead_cannot_grow_the_queue() {
        // The pelvis 1000 s ahead for 5000 instants: femur and tibia go unpaired as they
        // come, the pelvis queue stops at its limit and drops the oldest.
        let mut s = sampler(0.0005);
        let (measured, skipped) = stream(
            &mut s,
            (0..5000).map(|k| T0 + k * 10 * MS),
            |t| t + 1000 * 1000 * MS,
            "w",
        );
        assert_eq!(measured, 0);
        assert_eq!(s.pending(), MAX_QUEUED_POSES);
        assert_eq!(
            count(&skipped, SkipReason::QueueFull(Body::Pelvis)),
            5000 - MAX_QUEUED_POSES
        );
        assert_eq!(count(&skipped, SkipReason::Unpaired(Body::Femur)), 5000);
    }

    #[test]
    fn the_queues_are_bounded_in_bytes_with_long_frame_ids() {
        // Pelvis and femur 1000 s ahead with 256-byte frame names: two queues of 1024
        // poses would take 2 × 1024 × (size + 256) > 512 KiB, so the byte limit holds them
        // to what fits, dropping the oldest of the longest queue.
        let mut s = sampler(0.0005);
        let m = LegConfig::builtin().measurer().unwrap();
        let frame = "f".repeat(MAX_FRAME_ID_LEN);
        let (mut out, mut skipped) = (Vec::new(), Vec::new());
        for k in 0..3000 {
            let t = T0 + k * 10 * MS;
            let ahead = t + 1000 * 1000 * MS;
            for (b, st) in Body::ALL.iter().zip([ahead, ahead, t]) {
                s.push(
                    *b,
                    pose(st, &frame, 0.0),
                    &m,
                    |_| true,
                    &mut out,
                    &mut skipped,
                );
            }
        }
        let each = std::mem::size_of::<(i64, TrackedPose<u32>, usize)>() + MAX_FRAME_ID_LEN;
        let fits = MAX_QUEUED_BYTES / each;
        assert!(2 * MAX_QUEUED_POSES > fits);
        // The byte limit, not the entry limit, holds them: more than one queue's worth,
        // never more than fits, and every pose accounted for.
        assert!(
            s.pending() > MAX_QUEUED_POSES && s.pending() <= fits,
            "{}",
            s.pending()
        );
        assert_eq!(s.queued_bytes(), s.pending() * each);
        let full = skipped
            .iter()
            .filter(|r| matches!(r, SkipReason::QueueFull(_)))
            .count();
        let unpaired = skipped
            .iter()
            .filter(|r| matches!(r, SkipReason::Unpaired(_)))
            .count();
        assert!(full > 0);
        assert_eq!(s.pending() + full + unpaired, 3 * 3000);
    }

    #[test]
    fn far_bodies_are_refused_as_poses_and_mismatched_lengths_as_samples() {
        // Instants 10 ms apart (beyond the tolerance), the straight leg in the default
        // calibration: femur body at the hip center, tibia body at the tibia top.
        let m = LegConfig::builtin().measurer().unwrap();
        let mut s = sampler(0.0005);
        let (mut out, mut skipped) = (Vec::new(), Vec::new());
        let mut instant = |k: i64, at: [[f64; 3]; 3]| {
            for (b, p) in Body::ALL.iter().zip(at) {
                let mut posed = pose(T0 + k * 10 * MS, "w", 0.0);
                posed.position = p;
                s.push(*b, posed, &m, |_| true, &mut out, &mut skipped);
            }
        };
        let leg = |femur_z: f64, tibia_z: f64| [[0.0; 3], [0.0, 0.0, femur_z], [0.0, 0.0, tibia_z]];
        instant(0, leg(0.0, -0.453));
        instant(1, [[1e300, -1e300, 0.0]; 3]);
        let mut far = leg(0.0, -0.453);
        far[2][0] = 1e15;
        instant(2, far);
        // The femur 30 mm up (femur 423 mm), then the tibia 30 mm down (tibia 402 mm).
        instant(3, leg(0.030, -0.453));
        instant(4, leg(0.0, -0.483));
        // 5 m from the origin is inside; 5.001 m is not.
        instant(
            5,
            [[0.0, 3.0, 4.0], [0.0, 3.0, 4.0], [0.0, 3.0, 4.0 - 0.453]],
        );
        instant(
            6,
            [[0.0, 3.0, 4.001], [0.0, 3.0, 4.0], [0.0, 3.0, 4.0 - 0.453]],
        );
        s.finish(&mut skipped);
        let kinds: Vec<&str> = out
            .iter()
            .map(|o| match o {
                Outcome::Measured(_) => "measured",
                Outcome::Implausible(why) => why.kind(),
                Outcome::Invalid(_) | Outcome::Filtered => "other",
            })
            .collect();
        assert_eq!(
            kinds,
            [
                "measured",
                "femur_length_mismatch",
                "tibia_length_mismatch",
                "measured"
            ]
        );
        match &out[1] {
            Outcome::Implausible(Implausible::FemurLength(l)) => {
                assert!(
                    (l.implied - 0.423).abs() < 1e-12 && l.configured == 0.453,
                    "{l:?}"
                )
            }
            o => panic!("{o:?}"),
        }
        match &out[2] {
            Outcome::Implausible(Implausible::TibiaLength(l)) => {
                assert!(
                    (l.implied - 0.402).abs() < 1e-12 && l.configured == 0.372,
                    "{l:?}"
                )
            }
            o => panic!("{o:?}"),
        }
        for b in Body::ALL {
            let far = if b == Body::Tibia { 2 } else { 1 };
            let pelvis_6 = usize::from(b == Body::Pelvis);
            assert_eq!(
                count(&skipped, SkipReason::OutsideWorkspace(b)),
                far + pelvis_6
            );
        }
        // Instant 2's pelvis and femur, instant 6's femur and tibia: left without partners.
        assert_eq!(count(&skipped, SkipReason::Unpaired(Body::Pelvis)), 1);
        assert_eq!(count(&skipped, SkipReason::Unpaired(Body::Femur)), 2);
        assert_eq!(count(&skipped, SkipReason::Unpaired(Body::Tibia)), 1);
    }

    #[test]
    fn zero_duplicate_and_overlong_frame_poses_are_refused_by_kind() {
        let m = LegConfig::builtin().measurer().unwrap();
        let mut s = sampler(0.0005);
        let (mut out, mut skipped) = (Vec::new(), Vec::new());
        let mut push =
            |s: &mut Sampler<u32>, b, p| s.push(b, p, &m, |_| true, &mut out, &mut skipped);
        assert!(!push(&mut s, Body::Pelvis, pose(0, "w", 0.0)));
        assert!(push(&mut s, Body::Pelvis, pose(T0, "w", 0.0)));
        assert!(!push(&mut s, Body::Pelvis, pose(T0, "w", 0.0)));
        let long = "x".repeat(MAX_FRAME_ID_LEN + 1);
        assert!(!push(&mut s, Body::Femur, pose(T0, &long, 0.0)));
        // 256 bytes is still a frame name; the sample pairs.
        let longest = "x".repeat(MAX_FRAME_ID_LEN);
        assert!(push(&mut s, Body::Femur, pose(T0, "w", 0.0)));
        assert!(push(&mut s, Body::Tibia, pose(T0, "w", -0.453)));
        assert!(push(&mut s, Body::Pelvis, pose(T0 + MS, &longest, 0.0)));
        assert_eq!(
            skipped,
            vec![
                SkipReason::ZeroStamp(Body::Pelvis),
                SkipReason::Duplicate(Body::Pelvis),
                SkipReason::FrameIdTooLong(Body::Femur),
            ]
        );
        assert!(matches!(out[..], [Outcome::Measured(_)]));
    }
}
