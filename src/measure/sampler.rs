//! The one measurement pipeline: tracked poses in, measured samples out. Pairing by
//! header stamp, validation of each pose, the check that the three bodies of a sample
//! are in one frame, and the measurement, in that order. The live node, the offline
//! replay and the calibration all drive this, so a bag played live and replayed offline
//! give the same samples.

use super::{Body, Measurement, Measurer, Paired, Pairer, RigidPose, SkipReason};

/// One pose as it came: stamp, frame, pose, and what the caller needs back with the
/// sample (`tag`: an arrival time, a log time).
#[derive(Debug, Clone)]
pub struct TrackedPose<T> {
    pub stamp_ns: i64,
    pub frame_id: String,
    pub position: [f64; 3],
    /// x, y, z, w as in the message (not normalised).
    pub orientation: [f64; 4],
    pub tag: T,
}

/// A measured sample.
#[derive(Debug, Clone)]
pub struct Sample<T> {
    /// The pelvis pose's header stamp (ns), the sample's identity.
    pub stamp_ns: i64,
    /// The tracking frame the three bodies share.
    pub frame_id: String,
    pub pelvis: RigidPose,
    pub femur: RigidPose,
    pub tibia: RigidPose,
    /// The tags of the pelvis, femur and tibia poses.
    pub tags: [T; 3],
    pub measurement: Measurement,
}

/// What became of one paired sample.
#[derive(Debug, Clone)]
pub enum Outcome<T> {
    Measured(Box<Sample<T>>),
    /// Refused by validation, the frame check or the measurement; the reason names what.
    Invalid(String),
    /// Left out by the caller's filter (e.g. a pose that arrived too long ago).
    Filtered,
}

#[derive(Debug)]
pub struct Sampler<T> {
    tolerance_s: f64,
    pairer: Pairer<TrackedPose<T>>,
    paired: Vec<Paired<TrackedPose<T>>>,
}

impl<T: Clone> Sampler<T> {
    pub fn new(pairing_tolerance_s: f64) -> Self {
        Self {
            tolerance_s: pairing_tolerance_s,
            pairer: Pairer::new(pairing_tolerance_s),
            paired: Vec::new(),
        }
    }

    pub fn tolerance(&self) -> f64 {
        self.tolerance_s
    }

    /// Forgets every queued pose (a tracker that restarts its stamps).
    pub fn reset(&mut self) {
        self.pairer = Pairer::new(self.tolerance_s);
    }

    pub fn pending(&self) -> usize {
        self.pairer.pending()
    }

    pub fn drop_older_than(&mut self, stamp_ns: i64, skipped: &mut Vec<SkipReason>) {
        self.pairer.drop_older_than(stamp_ns, skipped);
    }

    /// Poses still waiting for a partner at the end of a stream.
    pub fn finish(&mut self, skipped: &mut Vec<SkipReason>) {
        self.pairer.finish(skipped);
    }

    /// One pose: the outcome of every sample it completes goes to `out` (usually none or
    /// one), poses it makes unpairable to `skipped`. `keep` sees the three tags of a
    /// paired sample before anything is computed.
    pub fn push(
        &mut self,
        body: Body,
        pose: TrackedPose<T>,
        measurer: &Measurer,
        keep: impl Fn(&[T; 3]) -> bool,
        out: &mut Vec<Outcome<T>>,
        skipped: &mut Vec<SkipReason>,
    ) {
        self.pairer
            .push(body, pose.stamp_ns, pose, &mut self.paired, skipped);
        for p in self.paired.drain(..) {
            let [pelvis, femur, tibia] = p.items;
            let tags = [pelvis.tag.clone(), femur.tag.clone(), tibia.tag.clone()];
            if !keep(&tags) {
                out.push(Outcome::Filtered);
                continue;
            }
            out.push(measure(p.stamp_ns, [pelvis, femur, tibia], tags, measurer));
        }
    }
}

fn measure<T>(
    stamp_ns: i64,
    poses: [TrackedPose<T>; 3],
    tags: [T; 3],
    measurer: &Measurer,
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
    let result = get(Body::Pelvis, &pelvis).and_then(|pp| {
        let f = get(Body::Femur, &femur)?;
        let t = get(Body::Tibia, &tibia)?;
        measurer.measure(&pp, &f, &t).map(|m| (pp, f, t, m))
    });
    match result {
        Ok((pelvis_pose, femur_pose, tibia_pose, measurement)) => {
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
    use crate::config::LegConfig;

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
        let mut s = Sampler::new(0.002);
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
}
