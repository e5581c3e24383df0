//! What one accepted parameter set runs with, built once: the leg, the knee coupling, the
//! measurement pipeline, the URDF link tree and its text, and the frame targets are
//! published in. It is the Model of Pinocchio's Model/Data split: [`NodeModel::new`] is
//! the only place settings become a runnable model, and refuses what cannot run; the
//! parameter gate keeps the model it judged with, and the core swaps it in whole. Nothing
//! in it changes while the node runs; the core's mutable state is beside it.

use std::sync::Arc;

use super::commands::CommandModel;
use super::learning::Learner;
use crate::measure::Measurer;
use crate::model::{JointLimits, Leg, Side};
use crate::params::Settings;
use crate::urdf::{LinkTree, ROOT_LINK};

/// Why settings make no runnable model. Each names the parameter when there is one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The patient does not make a leg, coupling curves or a URDF.
    #[error("patient: {0}")]
    Model(String),
    /// A node parameter contradicts the model (its name leads the text).
    #[error("{0}")]
    Param(String),
}

/// The frame foot targets are published in.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TargetFrame {
    /// The URDF root (`frame_prefix` + `pelvis`): needs no tracking.
    Root(String),
    /// The tracker's frame: needs a fresh pelvis pose in it.
    Tracker(String),
}

impl TargetFrame {
    /// The frame id the targets carry.
    pub fn id(&self) -> &str {
        match self {
            TargetFrame::Root(id) | TargetFrame::Tracker(id) => id,
        }
    }
}

/// Everything one parameter set builds. See the module documentation.
#[derive(Debug, Clone)]
pub struct NodeModel {
    /// What commands are checked against.
    pub command: CommandModel,
    /// The tracked bodies → measured angles and errors.
    pub measurer: Measurer,
    /// The URDF link tree and text, shared with the next model when it has the same leg.
    pub description: Arc<Description>,
    /// Where foot targets are published.
    pub target_frame: TargetFrame,
    /// With `coupling.learn`: a learner at this model's prior, which the core copies when
    /// learning starts under this model.
    pub learner: Option<Learner>,
}

/// The URDF of one leg: its link tree (for /tf and /tf_static) and its text (for
/// `/robot_description`). Writing the text is most of what building a model costs
/// (BENCHMARKS.md), so a parameter set that leaves the leg as it is (side, lengths, joint
/// limits) shares the one it has.
#[derive(Debug, PartialEq)]
pub struct Description {
    /// The URDF's joints.
    pub tree: LinkTree,
    /// The URDF text.
    pub urdf: String,
    /// The leg it describes: side, femur and tibia lengths (m), and the joint limits.
    leg: (Side, f64, f64, JointLimits),
}

impl Description {
    fn of(leg: &Leg, limits: &JointLimits) -> Result<Self, BuildError> {
        let tree = LinkTree::new(leg, limits);
        let urdf = tree.urdf().map_err(|e| BuildError::Model(e.to_string()))?;
        Ok(Self {
            tree,
            urdf,
            leg: Self::key(leg, limits),
        })
    }

    fn key(leg: &Leg, limits: &JointLimits) -> (Side, f64, f64, JointLimits) {
        (leg.side(), leg.femur_length(), leg.tibia_length(), *limits)
    }
}

#[cfg(test)]
thread_local! {
    /// Builds on this thread, for the tests that a set is built once.
    pub(crate) static BUILDS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

impl NodeModel {
    /// Builds everything `s` describes, or says why it cannot run.
    pub fn new(s: &Settings) -> Result<Self, BuildError> {
        Self::build(s, None)
    }

    /// As [`new`](Self::new), sharing `previous` when it describes the same leg.
    pub fn build(s: &Settings, previous: Option<&Arc<Description>>) -> Result<Self, BuildError> {
        #[cfg(test)]
        BUILDS.with(|b| b.set(b.get() + 1));
        let model = |e: &dyn std::fmt::Display| BuildError::Model(e.to_string());
        let patient = &s.config;
        let leg = patient.leg().map_err(|e| model(&e))?;
        let coupling = patient.knee_coupling().map_err(|e| model(&e))?;
        let description = match previous {
            Some(d) if d.leg == Description::key(&leg, &patient.limits) => Arc::clone(d),
            _ => Arc::new(Description::of(&leg, &patient.limits)?),
        };
        let target_frame = target_frame(s, &description.tree)?;
        let measurer = Measurer::from_leg(
            leg.clone(),
            &patient.calibration,
            &patient.limits,
            coupling.clone(),
            &patient.uncertainty,
        );
        let learner = if s.node.learn {
            Some(Learner::new(&measurer, &patient.uncertainty).map_err(BuildError::Model)?)
        } else {
            None
        };
        let command = CommandModel::new(
            patient,
            leg,
            coupling,
            s.node.limits,
            s.node.apply_coupling_to_commands,
        );
        Ok(Self {
            command,
            measurer,
            description,
            target_frame,
            learner,
        })
    }
}

/// Any frame but the root is the tracker's; one of the leg's own links would say the
/// targets were in a frame they are not in.
fn target_frame(s: &Settings, tree: &LinkTree) -> Result<TargetFrame, BuildError> {
    let n = &s.node;
    if n.foot_target_frame == ROOT_LINK {
        return Ok(TargetFrame::Root(format!("{}{ROOT_LINK}", n.frame_prefix)));
    }
    if let Some(link) = tree.joints().iter().map(|j| j.child).find(|link| {
        n.foot_target_frame == *link || n.foot_target_frame == format!("{}{link}", n.frame_prefix)
    }) {
        return Err(BuildError::Param(format!(
            "foot_target_frame: '{}' is the leg's link '{link}'; targets are in '{ROOT_LINK}' \
             (the URDF root) or in the tracker's frame",
            n.foot_target_frame
        )));
    }
    Ok(TargetFrame::Tracker(n.foot_target_frame.clone()))
}
