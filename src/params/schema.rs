//! The one table of parameters: name, type, unit, default, range, description and the
//! layer that owns each. Loading a params file, `-p` overrides, the node's declarations
//! and descriptors, run-time sets, dumps, `config/default.yaml` and the README's table
//! are all driven from [`schema`]. Every numeric range is finite and excludes values that
//! would switch a safety rule off (a step limit longer than the leg, a zero period).

use std::f64::consts::PI;
use std::sync::OnceLock;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::settings::Settings;
use super::value::{quote, Type, Value};
use crate::model::{Joint, Side};

/// Which part of the program a parameter configures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layer {
    /// The patient's leg model: lengths, limits, procedures, sliding curve.
    Model,
    /// Tracking and the measured-versus-model pipeline.
    Measurement,
    /// The ROS 2 node: topics, frames, safety limits, timing.
    Node,
}

impl Layer {
    /// The layer's lower-case name, as dumps and descriptors show it.
    pub fn name(self) -> &'static str {
        match self {
            Layer::Model => "model",
            Layer::Measurement => "measurement",
            Layer::Node => "node",
        }
    }
}

/// What a string parameter must look like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Text {
    /// A ROS 2 topic name, relative (resolved in the node's namespace) or absolute.
    Topic,
    /// A TF frame id: non-empty, no whitespace, no leading '/'.
    Frame,
    /// Prepended to every TF frame id the node publishes: may be empty.
    FramePrefix,
    /// `right` or `left`.
    Side,
    /// The name of a configured procedure.
    Procedure,
    /// Canonical joint names, each at most once.
    Joints,
}

/// A parameter's type and the values it accepts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// A bool.
    Bool,
    /// `only`: the one value accepted (a parameter kept for launch-file compatibility).
    BoolOnly(bool),
    /// A finite double within `min..=max`.
    Double {
        /// Smallest accepted value (in the parameter's unit).
        min: f64,
        /// Largest accepted value.
        max: f64,
    },
    /// A double array, each element within `min..=max`.
    Doubles {
        /// Exact length, or `None` for at least two.
        len: Option<usize>,
        /// Smallest accepted element.
        min: f64,
        /// Largest accepted element.
        max: f64,
    },
    /// A string of the given form.
    String(Text),
    /// A string array, each element of the given form.
    Strings(Text),
}

impl Kind {
    /// The ROS 2 parameter type values of this kind have.
    pub fn ty(&self) -> Type {
        match self {
            Kind::Bool | Kind::BoolOnly(_) => Type::Bool,
            Kind::Double { .. } => Type::Double,
            Kind::Doubles { .. } => Type::Doubles,
            Kind::String(_) => Type::String,
            Kind::Strings(_) => Type::Strings,
        }
    }

    /// The numeric range, for descriptors.
    pub fn range(&self) -> Option<(f64, f64)> {
        match *self {
            Kind::Double { min, max } | Kind::Doubles { min, max, .. } => Some((min, max)),
            _ => None,
        }
    }
}

/// How a parameter reads and writes its slot in [`Settings`].
#[derive(Clone, Copy)]
pub(super) enum Access {
    Bool(fn(&Settings) -> bool, fn(&mut Settings, bool)),
    Double(fn(&Settings) -> f64, fn(&mut Settings, f64)),
    Text(fn(&Settings) -> String, fn(&mut Settings, String)),
    Vec3(
        fn(&Settings) -> Vector3<f64>,
        fn(&mut Settings, Vector3<f64>),
    ),
    Doubles(fn(&Settings) -> Vec<f64>, fn(&mut Settings, Vec<f64>)),
    Side,
    Orientation,
    Limit(Joint, bool),
    /// ros2-client's own parameter: not stored in [`Settings`].
    None,
}

/// One parameter of the schema: its name, type and range, unit, description and owner.
pub struct Spec {
    /// Dotted name, as `ros2 param` shows it (e.g. `patient.femur_length`).
    pub name: String,
    /// Type and accepted values.
    pub kind: Kind,
    /// SI unit ("" for none).
    pub unit: &'static str,
    /// One-line description, for descriptors, dumps and the README.
    pub description: String,
    /// The layer that owns the parameter.
    pub layer: Layer,
    /// Read at start-up only (`--params-file`, `-p`, `-r`); a run-time set is refused.
    pub read_only: bool,
    pub(super) access: Access,
}

impl std::fmt::Debug for Spec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Spec").field("name", &self.name).finish()
    }
}

impl Spec {
    /// The value of this parameter in `s`.
    pub fn get(&self, s: &Settings) -> Value {
        match self.access {
            Access::Bool(g, _) => Value::Bool(g(s)),
            Access::Double(g, _) => Value::Double(g(s)),
            Access::Text(g, _) => Value::String(g(s)),
            Access::Vec3(g, _) => Value::Doubles(g(s).as_slice().to_vec()),
            Access::Doubles(g, _) => Value::Doubles(g(s)),
            Access::Side => Value::String(s.config.side.name().to_owned()),
            Access::Orientation => {
                let q = s.config.calibration.pelvis_body_from_w.quaternion();
                Value::Doubles(vec![q.i, q.j, q.k, q.w])
            }
            Access::Limit(j, upper) => {
                let l = s.config.limits.get(j);
                Value::Double(if upper { l.upper } else { l.lower })
            }
            Access::None => match self.kind {
                Kind::BoolOnly(b) => Value::Bool(b),
                _ => Value::Bool(false),
            },
        }
    }

    /// Stores an already checked value (see [`Spec::check`]).
    pub(super) fn put(&self, s: &mut Settings, v: Value) -> Result<(), String> {
        match (self.access, v) {
            (Access::Bool(_, p), Value::Bool(b)) => p(s, b),
            (Access::Double(_, p), Value::Double(x)) => p(s, x),
            (Access::Text(_, p), Value::String(t)) => p(s, t),
            (Access::Vec3(_, p), Value::Doubles(v)) if v.len() == 3 => {
                p(s, Vector3::new(v[0], v[1], v[2]))
            }
            (Access::Doubles(_, p), Value::Doubles(v)) => p(s, v),
            (Access::Side, Value::String(t)) => {
                s.config.side = match t.as_str() {
                    "right" => Side::Right,
                    _ => Side::Left,
                }
            }
            (Access::Orientation, Value::Doubles(v)) if v.len() == 4 => {
                let q = Quaternion::new(v[3], v[0], v[1], v[2]);
                let n = q.norm();
                if (n - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                    return Err(format!(
                        "must be a unit quaternion [qx, qy, qz, qw], its norm is {n}"
                    ));
                }
                s.config.calibration.pelvis_body_from_w = UnitQuaternion::from_quaternion(q);
            }
            (Access::Limit(j, upper), Value::Double(x)) => {
                let l = &mut s.config.limits.0[j.index()];
                if upper {
                    l.upper = x
                } else {
                    l.lower = x
                }
            }
            (Access::None, _) => {}
            (_, v) => {
                return Err(format!(
                    "expected {}, got {}",
                    self.kind.ty().name(),
                    v.describe()
                ))
            }
        }
        Ok(())
    }

    /// What can be said of `v` alone: type, finiteness, range, form.
    pub fn check(&self, v: &Value) -> Result<(), String> {
        if v.ty() != self.kind.ty() {
            return Err(format!(
                "expected {}, got {} ({})",
                self.kind.ty().name(),
                v.ty().name(),
                v.describe()
            ));
        }
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        let in_range = |x: f64, min: f64, max: f64| -> Result<(), String> {
            if x.is_finite() && min <= x && x <= max {
                Ok(())
            } else {
                Err(format!("{} is outside [{min}, {max}]{unit}", number(x)))
            }
        };
        match (&self.kind, v) {
            (Kind::BoolOnly(only), Value::Bool(b)) if b != only => Err(format!(
                "{b} is not supported: leg_dh stamps outputs with their input's stamp and judges \
                 staleness by arrival time on a monotonic clock, so it runs on no ROS clock; \
                 leave it {only}"
            )),
            (Kind::Double { min, max }, Value::Double(x)) => in_range(*x, *min, *max),
            (Kind::Doubles { len, min, max }, Value::Doubles(xs)) => {
                match len {
                    Some(n) if xs.len() != *n => {
                        return Err(format!("needs {n} numbers, got {}", xs.len()))
                    }
                    None if xs.len() < 2 => {
                        return Err(format!("needs at least 2 numbers, got {}", xs.len()))
                    }
                    _ => {}
                }
                xs.iter().try_for_each(|x| in_range(*x, *min, *max))
            }
            (Kind::String(t), Value::String(s)) => check_text(*t, s),
            (Kind::Strings(t), Value::Strings(v)) => {
                v.iter().try_for_each(|s| check_text(*t, s))?;
                if let Some(d) = v.iter().enumerate().find(|(i, s)| v[..*i].contains(s)) {
                    return Err(format!("{} is listed twice", quote(d.1)));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
}

/// A number as a reason shows it: 1e300, not three hundred digits.
fn number(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Quaternions further than this from unit norm are refused rather than normalised.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Longest topic name or frame id accepted (a name is not a payload).
pub const MAX_NAME_LEN: usize = 256;

/// ROS 2 topic name rules (relative or absolute; tokens of letters, digits and '_', not
/// starting with a digit). Written out because the model library has no ROS dependency.
pub fn is_topic_name(s: &str) -> bool {
    let body = s.strip_prefix('/').unwrap_or(s);
    !body.is_empty()
        && s.len() <= MAX_NAME_LEN
        && body.split('/').all(|t| {
            !t.is_empty()
                && !t.starts_with(|c: char| c.is_ascii_digit())
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        })
}

fn check_text(t: Text, s: &str) -> Result<(), String> {
    let frame_ok = |s: &str| {
        s.len() <= MAX_NAME_LEN
            && !s.starts_with('/')
            && s.chars()
                .all(|c| c.is_ascii_graphic() && c != '"' && c != '\'')
    };
    let ok = match t {
        Text::Topic => is_topic_name(s),
        Text::Frame => !s.is_empty() && frame_ok(s),
        Text::FramePrefix => frame_ok(s),
        Text::Side => s == "right" || s == "left",
        Text::Procedure => {
            !s.is_empty()
                && s.len() <= MAX_NAME_LEN
                && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        }
        Text::Joints => Joint::from_name(s).is_some(),
    };
    if ok {
        return Ok(());
    }
    let q = quote(s);
    Err(match t {
        Text::Topic => format!("{q} is not a valid ROS topic name"),
        Text::Frame => format!(
            "{q} is not a valid frame id (non-empty, at most {MAX_NAME_LEN} bytes, no spaces or quotes, no leading '/')"
        ),
        Text::FramePrefix => format!(
            "{q} is not a valid frame prefix (at most {MAX_NAME_LEN} bytes, no spaces or quotes, no leading '/')"
        ),
        Text::Side => format!("{q} is not a side (right or left)"),
        Text::Procedure => format!("{q} is not a procedure name (letters, digits, '_')"),
        Text::Joints => format!(
            "unknown joint name {q} (expected one of {})",
            crate::model::JOINT_NAMES.join(", ")
        ),
    })
}

/// The default limit of `joint` (anatomical, rad or m), from the leg table.
pub fn default_limit(joint: Joint) -> (f64, f64) {
    let l = crate::model::table::RIGHT.rows[joint.index()].limit;
    (l.lower, l.upper)
}

/// The default procedures: name, free joints, why.
pub const DEFAULT_PROCEDURES: [(&str, &[Joint], &str); 2] = [
    ("full", &Joint::ALL, "every joint free"),
    (
        "knee_arthroscopy",
        &[
            Joint::BodyAlign,
            Joint::HipFlexion,
            Joint::HipAdduction,
            Joint::KneeFlexion,
            Joint::KneeVarus,
            Joint::KneeMedial,
            Joint::KneeRotation,
        ],
        "the paper's Discussion: links 1, 2, 3, 5, 7, 8 and 10",
    ),
];

/// The prefix of the procedure family: `procedures.<name>` lists a procedure's free
/// joints; names come from the params file, so this is the one open-ended entry.
pub const PROCEDURES: &str = "procedures";

/// The spec a procedure entry has (any name under [`PROCEDURES`]).
pub fn procedure_spec(name: &str) -> Spec {
    Spec {
        name: format!("{PROCEDURES}.{name}"),
        kind: Kind::Strings(Text::Joints),
        unit: "",
        description: "Free joints of this procedure (canonical names); every other joint is \
                      locked at the straight leg"
            .into(),
        layer: Layer::Model,
        read_only: false,
        access: Access::None,
    }
}

struct Row {
    name: &'static str,
    kind: Kind,
    unit: &'static str,
    default: Value,
    description: &'static str,
    layer: Layer,
    read_only: bool,
    access: Access,
}

fn d(min: f64, max: f64) -> Kind {
    Kind::Double { min, max }
}

fn pts(len: usize, min: f64, max: f64) -> Kind {
    Kind::Doubles {
        len: Some(len),
        min,
        max,
    }
}

fn v3(x: f64, y: f64, z: f64) -> Value {
    Value::Doubles(vec![x, y, z])
}

fn s(t: &str) -> Value {
    Value::String(t.to_owned())
}

macro_rules! double {
    ($($f:ident).+) => {
        Access::Double(|s| s.$($f).+, |s, v| s.$($f).+ = v)
    };
}
macro_rules! boolean {
    ($($f:ident).+) => {
        Access::Bool(|s| s.$($f).+, |s, v| s.$($f).+ = v)
    };
}
macro_rules! text {
    ($($f:ident).+) => {
        Access::Text(|s| s.$($f).+.clone(), |s, v| s.$($f).+ = v)
    };
}
macro_rules! vec3 {
    ($($f:ident).+) => {
        Access::Vec3(|s| s.$($f).+, |s, v| s.$($f).+ = v)
    };
}
macro_rules! doubles {
    ($($f:ident).+) => {
        Access::Doubles(|s| s.$($f).+.clone(), |s, v| s.$($f).+ = v)
    };
}

fn rows() -> Vec<Row> {
    use Layer::{Measurement as M, Model, Node};
    let row = |name, kind, unit, default, description, layer, read_only, access| Row {
        name,
        kind,
        unit,
        default,
        description,
        layer,
        read_only,
        access,
    };
    let topic = |name, default: &str, description| {
        row(
            name,
            Kind::String(Text::Topic),
            "",
            s(default),
            description,
            Node,
            true,
            Access::None,
        )
    };
    let point = |name, default, description, access| {
        row(
            name,
            pts(3, -2.0, 2.0),
            "m",
            default,
            description,
            M,
            false,
            access,
        )
    };
    let mut r = vec![
        row("patient.side", Kind::String(Text::Side), "", s("right"), "Which leg: right or left (a left leg is the right one mirrored through the sagittal plane)", Model, false, Access::Side),
        row("patient.femur_length", d(0.2, 0.7), "m", Value::Double(0.453), "L4: hip center to femoral condyle center, from CT", Model, false, double!(config.femur_length)),
        row("patient.tibia_length", d(0.15, 0.6), "m", Value::Double(0.372), "L10: tibia top to ankle center, from CT", Model, false, double!(config.tibia_length)),
        row("procedure", Kind::String(Text::Procedure), "", s("full"), "The procedure used when a command names none", Model, false, text!(config.procedure)),
        point("calibration.pelvis.hip_center", v3(0.0, 0.0, 0.0), "Hip center in the pelvis body's frame, from CT", vec3!(config.calibration.hip_center)),
        row("calibration.pelvis.model_frame_orientation", pts(4, -1.0, 1.0), "", Value::Doubles(vec![0.0, 0.0, 0.0, 1.0]), "W's axes in the pelvis body's frame, unit quaternion [qx, qy, qz, qw]", M, false, Access::Orientation),
        point("calibration.femur.condyle_center", v3(0.0, 0.0, -0.453), "Femoral condyle center in the femur body's frame, from CT", vec3!(config.calibration.condyle_center)),
        point("calibration.femur.ml_axis", v3(1.0, 0.0, 0.0), "Femoral medio-lateral axis in the femur body's frame, pointing lateral", vec3!(config.calibration.femur_ml_axis)),
        point("calibration.tibia.tibia_top", v3(0.0, 0.0, 0.0), "Tibia top in the tibia body's frame, from CT", vec3!(config.calibration.tibia_top)),
        point("calibration.tibia.ankle_center", v3(0.0, 0.0, -0.372), "Ankle center in the tibia body's frame, from CT", vec3!(config.calibration.ankle_center)),
        point("calibration.tibia.ml_axis", v3(1.0, 0.0, 0.0), "Tibial medio-lateral axis in the tibia body's frame, pointing lateral", vec3!(config.calibration.tibia_ml_axis)),
        row("uncertainty.phi", d(0.0, 0.1), "rad", Value::Double(0.2f64.to_radians()), "Angular error of the mechanical axes (0.2 deg)", M, false, double!(config.uncertainty.phi)),
        row("uncertainty.k_c", d(0.0, 0.005), "m", Value::Double(0.0003), "CT point error", M, false, double!(config.uncertainty.k_c)),
        row("uncertainty.k_xz", d(0.0, 0.005), "m", Value::Double(0.00056), "Knee x-z translation error", M, false, double!(config.uncertainty.k_xz)),
        row("uncertainty.k_ts_max", d(0.0, 0.05), "m", Value::Double(0.021), "Maximum tibial sliding", M, false, double!(config.uncertainty.k_ts_max)),
        row("coupling.flexion_knots", Kind::Doubles { len: None, min: -PI, max: PI }, "rad", Value::Doubles(vec![0.0, 86.6f64.to_radians(), 120f64.to_radians()]), "Knee flexion at the knots of the sliding curve, strictly increasing", Model, false, doubles!(config.coupling.flexion_knots)),
        row("coupling.sliding_knots", Kind::Doubles { len: None, min: -0.05, max: 0.05 }, "m", Value::Doubles(vec![0.0, 0.0145, 0.021]), "Knee sliding (anterior tibial translation) at the flexion knots: a shape-preserving cubic of flexion, flat outside the knots", Model, false, doubles!(config.coupling.sliding_knots)),
        row("coupling.medial_knots", Kind::Doubles { len: None, min: -0.02, max: 0.02 }, "m", Value::Doubles(vec![0.0, 0.0, 0.0]), "Medial tibial translation at the flexion knots (same curve kind)", Model, false, doubles!(config.coupling.medial_knots)),
        row("coupling.gap_knots", Kind::Doubles { len: None, min: -0.02, max: 0.02 }, "m", Value::Doubles(vec![0.0, 0.0, 0.0]), "Knee distraction at the flexion knots (same curve kind)", Model, false, doubles!(config.coupling.gap_knots)),
        row("coupling.apply_to_commands", Kind::Bool, "", Value::Bool(false), "Replace a command's knee_sliding, knee_medial and knee_gap by the coupling curves at its knee_flexion", Node, false, boolean!(node.apply_coupling_to_commands)),
        row("coupling.learn", Kind::Bool, "", Value::Bool(false), "Learn the patient's hip center and knee curves from every tracking sample (published on leg/knee_calibration; model_error's coupled error uses the learned curves; ~/apply_calibration applies them)", Node, false, boolean!(node.learn)),
        row("tracking.pelvis_topic", Kind::String(Text::Topic), "", s("tracking/pelvis"), "Pelvis rigid body (geometry_msgs/msg/PoseStamped)", M, true, text!(config.tracking.pelvis_topic)),
        row("tracking.femur_topic", Kind::String(Text::Topic), "", s("tracking/femur"), "Femur rigid body (geometry_msgs/msg/PoseStamped)", M, true, text!(config.tracking.femur_topic)),
        row("tracking.tibia_topic", Kind::String(Text::Topic), "", s("tracking/tibia"), "Tibia rigid body (geometry_msgs/msg/PoseStamped)", M, true, text!(config.tracking.tibia_topic)),
        row("tracking.pairing_tolerance", d(0.0, 0.1), "s", Value::Double(0.002), "Largest header-stamp difference between the three bodies of one sample", M, false, double!(config.tracking.pairing_tolerance)),
        row("tracking.workspace_radius", d(0.1, 100.0), "m", Value::Double(5.0), "A tracked body farther than this from the tracking frame's origin is refused pose by pose (counted as outside_workspace): nothing is measured, put on /tf or learned from it. At most 100 m, beyond any tracking volume, so the rule cannot be switched off", M, false, double!(config.tracking.workspace_radius)),
        row("tracking.max_length_mismatch", d(0.001, 0.1), "m", Value::Double(0.015), "A sample whose bodies imply a femur length (hip center to condyle center) or tibia length (the femur's condyle center to the tibia's ankle center) off patient.femur_length or patient.tibia_length by more than this is refused (counted per segment): a body slipped on the bone or misassigned. From 1 mm, above CT and marker error, to 0.1 m, a fifth of a segment", M, false, double!(config.tracking.max_length_mismatch)),
        row("foot_target_frame", Kind::String(Text::Frame), "", s("pelvis"), "The one frame foot targets are published in: 'pelvis' (the URDF root), or the tracker's frame, which needs a fresh pelvis pose for every target", Node, true, text!(node.foot_target_frame)),
        row("frame_prefix", Kind::String(Text::FramePrefix), "", s(""), "Prepended to the URDF's frame ids on /tf and in foot targets (one per leg when two run)", Node, true, text!(node.frame_prefix)),
        row("publish_tf", Kind::Bool, "", Value::Bool(true), "Publish the tracked leg on /tf and its fixed joints on /tf_static", Node, true, boolean!(node.publish_tf)),
        row("max_foot_step", d(0.0001, 0.1), "m", Value::Double(0.020), "Largest foot translation between consecutive published targets, and the most the held target may move in no time", Node, false, double!(node.limits.max_foot_step)),
        row("max_foot_rotation_step", d(0.001, 0.5), "rad", Value::Double(0.1), "Largest foot rotation between consecutive published targets, and the most the held target may turn in no time", Node, false, double!(node.limits.max_foot_rotation_step)),
        row("max_foot_speed", d(0.001, 2.0), "m/s", Value::Double(0.5), "Largest foot speed: over any interval T within motion_window, the held target moves at most max_foot_step + max_foot_speed * T (arrival time on the node's monotonic clock)", Node, false, double!(node.limits.max_foot_speed)),
        row("max_foot_angular_speed", d(0.001, 10.0), "rad/s", Value::Double(2.0), "Largest foot angular speed: over any interval T within motion_window, the held target turns at most max_foot_rotation_step + max_foot_angular_speed * T", Node, false, double!(node.limits.max_foot_angular_speed)),
        row("motion_window", d(0.1, 10.0), "s", Value::Double(1.0), "How far back the speed limits judge every pair of instants of the held target (a target is held from its arrival until the next is published)", Node, false, double!(node.limits.motion_window)),
        row("command_max_delay", d(0.005, 2.0), "s", Value::Double(0.1), "A command arriving this much later than the command stream's commands do (stamp minus arrival, against the stream's least delayed) is stale and refused; after this long with no command the stream starts again", Node, false, double!(node.command_max_delay)),
        row("startup_discovery_wait", d(0.1, 30.0), "s", Value::Double(2.0), "Discovery at start-up before the node checks the ROS graph for another node of its fully qualified name (and exits if it finds one); no target is published before", Node, true, double!(node.startup_discovery_wait)),
        row("tracking_timeout", d(0.001, 10.0), "s", Value::Double(0.050), "A body whose last pose arrived longer ago than this is stale", Node, false, double!(node.tracking_timeout)),
        row("diagnostics_period", d(0.01, 60.0), "s", Value::Double(1.0), "Period of /diagnostics", Node, false, double!(node.diagnostics_period)),
        row("target_liveliness_lease", d(0.2, 60.0), "s", Value::Double(0.5), "Liveliness lease (AUTOMATIC) the foot-target writer offers: a subscriber that requests it hears within it that the node is gone. The node asserts liveliness every third of the lease; under 0.2 s a busy host could delay the assertions enough to report a live node lost", Node, true, double!(node.target_liveliness_lease)),
        row("target_writer_reset_after", d(1.0, 600.0), "s", Value::Double(5.0), "A foot-target writer whose send window has stayed full this long (a subscriber acknowledging nothing, or a reliable stream that cannot repair itself) is replaced by a new one, so the other subscribers get targets again", Node, false, double!(node.target_writer_reset_after)),
        topic("topics.desired_joint_angles", "leg/desired_joint_angles", "Commands (leg_msgs/msg/LegJointAngles)"),
        topic("topics.desired_joint_states", "leg/desired_joint_states", "Commands by canonical joint name (sensor_msgs/msg/JointState)"),
        topic("topics.foot_target", "leg/foot_target", "Foot targets (geometry_msgs/msg/PoseStamped)"),
        topic("topics.model_error", "leg/model_error", "Model versus measured (leg_msgs/msg/ModelError)"),
        topic("topics.knee_calibration", "leg/knee_calibration", "What the node learns of the patient's knee (leg_msgs/msg/KneeCalibration, transient local)"),
        topic("topics.joint_states", "leg/joint_states", "Measured joints, URDF names (sensor_msgs/msg/JointState)"),
        topic("topics.robot_description", "robot_description", "The URDF (std_msgs/msg/String, transient local)"),
        topic("topics.diagnostics", "/diagnostics", "Status (diagnostic_msgs/msg/DiagnosticArray)"),
        topic("topics.tf", "/tf", "The tracked leg (tf2_msgs/msg/TFMessage)"),
        topic("topics.tf_static", "/tf_static", "The URDF's fixed joints (tf2_msgs/msg/TFMessage, transient local)"),
        row("use_sim_time", Kind::BoolOnly(false), "", Value::Bool(false), "Accepted as false only: the node runs on no ROS clock", Node, true, Access::None),
    ];
    // Topic fields: their access needs the field, which `topic` cannot take as a closure.
    let topic_access: [(&str, Access); 10] = [
        (
            "topics.knee_calibration",
            text!(node.topics.knee_calibration),
        ),
        (
            "topics.desired_joint_angles",
            text!(node.topics.desired_joint_angles),
        ),
        (
            "topics.desired_joint_states",
            text!(node.topics.desired_joint_states),
        ),
        ("topics.foot_target", text!(node.topics.foot_target)),
        ("topics.model_error", text!(node.topics.model_error)),
        ("topics.joint_states", text!(node.topics.joint_states)),
        (
            "topics.robot_description",
            text!(node.topics.robot_description),
        ),
        ("topics.diagnostics", text!(node.topics.diagnostics)),
        ("topics.tf", text!(node.topics.tf)),
        ("topics.tf_static", text!(node.topics.tf_static)),
    ];
    for row in &mut r {
        if let Some((_, a)) = topic_access.iter().find(|(n, _)| *n == row.name) {
            row.access = *a;
        }
    }
    r
}

/// Every parameter, in the order of a dump, with its default.
pub fn schema() -> &'static [(Spec, Value)] {
    static SCHEMA: OnceLock<Vec<(Spec, Value)>> = OnceLock::new();
    SCHEMA.get_or_init(|| {
        let mut out = Vec::new();
        let mut rows = rows().into_iter().peekable();
        // patient.* and procedure first, then the joint limits, then the rest.
        while let Some(r) = rows.next_if(|r| r.name.starts_with("patient.")) {
            out.push(spec(r));
        }
        for joint in Joint::ALL {
            let crate::model::table::DefaultLimit {
                bound, note: why, ..
            } = crate::model::table::RIGHT.rows[joint.index()].limit;
            // The bound of a joint's limits: the schema's range, so a set beyond it is
            // refused like any other out-of-range value, naming the range.
            let (lo, hi) = default_limit(joint);
            for (upper, value) in [(false, lo), (true, hi)] {
                out.push((
                    Spec {
                        name: format!(
                            "joint_limits.{}.{}",
                            joint.name(),
                            if upper { "upper" } else { "lower" }
                        ),
                        kind: d(bound.lower, bound.upper),
                        unit: joint.unit(),
                        description: format!(
                            "{} limit of {} ({why}); the straight leg (0) must lie inside; \
                             the range is the joint's bound ({})",
                            if upper { "Upper" } else { "Lower" },
                            joint.name(),
                            bound.note
                        ),
                        layer: Layer::Model,
                        read_only: false,
                        access: Access::Limit(joint, upper),
                    },
                    Value::Double(value),
                ));
            }
        }
        out.extend(rows.map(spec));
        out
    })
}

fn spec(r: Row) -> (Spec, Value) {
    (
        Spec {
            name: r.name.to_owned(),
            kind: r.kind,
            unit: r.unit,
            description: r.description.to_owned(),
            layer: r.layer,
            read_only: r.read_only,
            access: r.access,
        },
        r.default,
    )
}

/// The spec of `name`, `None` for an unknown name. Procedures are matched by prefix.
pub fn lookup(name: &str) -> Option<std::borrow::Cow<'static, Spec>> {
    if let Some((s, _)) = schema().iter().find(|(s, _)| s.name == name) {
        return Some(std::borrow::Cow::Borrowed(s));
    }
    let p = name.strip_prefix(PROCEDURES)?.strip_prefix('.')?;
    check_text(Text::Procedure, p).ok()?;
    Some(std::borrow::Cow::Owned(procedure_spec(p)))
}

impl Clone for Spec {
    fn clone(&self) -> Self {
        Spec {
            name: self.name.clone(),
            kind: self.kind,
            unit: self.unit,
            description: self.description.clone(),
            layer: self.layer,
            read_only: self.read_only,
            access: self.access,
        }
    }
}
