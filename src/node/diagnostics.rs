//! The node's `/diagnostics` content, without ROS: one status for the command path and
//! one for tracking, with the same keys in both (`accepted`, `rejected`, `stale`,
//! `last_rejection`, `not_sent`) so a monitor can read either the same way; one for the
//! live calibration; and the ERROR a node sends when its DDS threads are lost.

use std::time::{Duration, Instant};

use super::messages::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time};
use super::tracking::TrackingCounts;

/// `diagnostic_msgs/msg/DiagnosticStatus` level `OK`.
pub const OK: u8 = 0;
/// `diagnostic_msgs/msg/DiagnosticStatus` level `WARN`.
pub const WARN: u8 = 1;
/// `diagnostic_msgs/msg/DiagnosticStatus` level `ERROR`.
pub const ERROR: u8 = 2;

/// The command path's status name. Status names are "`<node name>: commands`",
/// "`<node name>: tracking`" and so on, so two legs on one `/diagnostics` stay apart.
pub const COMMANDS: &str = "commands";
/// The tracking status's name (after "`<node name>: `").
pub const TRACKING: &str = "tracking";
/// The live learning status's name (after "`<node name>: `").
pub const CALIBRATION: &str = "calibration";
/// The name of the status sent when the DDS threads stop (after "`<node name>: `").
pub const DDS: &str = "dds";

/// What became of the samples an output was given. DDS refuses a sample when a matched
/// reliable subscriber has left too many unacknowledged (a hung controller); the node then
/// drops it rather than wait, and counts it here. Runs of failures are what gets logged,
/// so a stuck subscriber costs two log lines, not one per sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SendStats {
    /// Samples DDS refused, all told.
    pub not_sent: u64,
    /// Writers replaced because a run lasted too long (see [`SendStats::reset_due`]).
    pub resets: u64,
    /// Samples refused since the last one that went out.
    run: u64,
    /// When the current run began, or the writer was last replaced during it.
    since: Option<Instant>,
}

impl SendStats {
    /// The latest sample was not sent.
    pub fn failing(&self) -> bool {
        self.run > 0
    }

    /// A sample went out. `Some(n)`: it ends a run of `n` that did not.
    pub fn sent(&mut self) -> Option<u64> {
        let ended = self.failing().then_some(self.run);
        self.run = 0;
        self.since = None;
        ended
    }

    /// A sample was refused at `now`. `true`: it starts a run.
    pub fn not_sent(&mut self, now: Instant) -> bool {
        self.not_sent += 1;
        self.run += 1;
        if self.run == 1 {
            self.since = Some(now);
        }
        self.run == 1
    }

    /// One send's outcome at `now`, counted: what it changes in what is reported.
    pub fn record(&mut self, sent: bool, now: Instant) -> SendChange {
        if sent {
            self.sent().map_or(SendChange::None, SendChange::Recovered)
        } else if self.not_sent(now) {
            SendChange::StartedFailing
        } else {
            SendChange::None
        }
    }

    /// The current run has lasted `after` or longer at `now`: the writer is to be
    /// replaced. A reliable writer's window stays full as long as one matched subscriber
    /// acknowledges nothing, and a stream whose repairs the subscriber never accepts stays
    /// stuck for good; a new writer starts with an empty window. The reset is counted, and
    /// the replacement gets its own `after` before the next.
    pub fn reset_due(&mut self, now: Instant, after: Duration) -> bool {
        match self.since {
            Some(t) if now.saturating_duration_since(t) >= after => {
                self.resets += 1;
                self.since = Some(now);
                true
            }
            _ => false,
        }
    }
}

/// What one send changed in an output's state: a run of refused samples starts (logged,
/// and on /rosout), or ends (logged with its length), or nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SendChange {
    /// Nothing to report: sent as before, or one more in a run already reported.
    None,
    /// Sent again after this many were not.
    Recovered(u64),
    /// The first sample of a run that was not sent.
    StartedFailing,
}

impl SendChange {
    /// The output's state changed, so /diagnostics should say so now.
    pub fn changed(self) -> bool {
        self != SendChange::None
    }
}

/// Command counters.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CommandStats {
    /// Commands that passed every check (each became a foot target).
    pub accepted: u64,
    /// Commands refused by a check (see [`CommandStats::last_rejection`]).
    pub rejected: u64,
    /// `field: reason` of the last rejection ("" before any).
    pub last_rejection: String,
    /// The most recent command was rejected (WARN until one is accepted).
    pub last_was_rejected: bool,
    /// Foot targets DDS refused to send (counted among `accepted`).
    pub targets: SendStats,
    /// Messages that did not decode, per topic ([`COMMAND_TOPICS`] order).
    pub malformed: [u64; 2],
    /// `topic: reason` of the last malformed message ("" before any).
    pub last_malformed: String,
    /// The most recent command message was malformed (WARN until one decodes).
    pub last_was_malformed: bool,
}

/// The command topics by their parameter name, the order of [`CommandStats::malformed`].
pub const COMMAND_TOPICS: [&str; 2] = ["desired_joint_angles", "desired_joint_states"];

/// One line of the totals, for the log at shutdown: what a run did, readable after it.
impl std::fmt::Display for CommandStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "commands accepted {}, rejected {}, malformed {}; foot targets not sent {}, writer resets {}",
            self.accepted,
            self.rejected,
            self.malformed.iter().sum::<u64>(),
            self.targets.not_sent,
            self.targets.resets
        )
    }
}

impl CommandStats {
    /// A command that became a foot target: clears the WARN of an earlier rejection or
    /// malformed message.
    pub fn accept(&mut self) {
        self.accepted += 1;
        self.last_was_rejected = false;
        self.last_was_malformed = false;
    }

    /// A message on command topic `topic` (an index into [`COMMAND_TOPICS`]) that did
    /// not decode.
    pub fn malformed(&mut self, topic: usize, reason: &str) {
        let Some(name) = COMMAND_TOPICS.get(topic) else {
            return;
        };
        self.malformed[topic] += 1;
        self.last_was_malformed = true;
        self.last_malformed = format!("{name}: {reason}");
    }

    /// A command refused on `field` for `reason` (kept as `last_rejection`).
    pub fn reject(&mut self, field: &str, reason: &str) {
        self.rejected += 1;
        self.last_was_rejected = true;
        self.last_was_malformed = false;
        // Rejection messages already start with their field; do not say it twice.
        self.last_rejection = if reason.starts_with(&format!("{field}:")) {
            reason.to_owned()
        } else {
            format!("{field}: {reason}")
        };
    }
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.to_owned(),
        value: value.to_string(),
    }
}

/// One of the node's statuses: named `<node>: <what>`, its hardware the node.
fn status(
    node: &str,
    what: &str,
    level: u8,
    message: String,
    values: Vec<KeyValue>,
) -> DiagnosticStatus {
    DiagnosticStatus {
        level,
        name: format!("{node}: {what}"),
        message,
        hardware_id: node.to_owned(),
        values,
    }
}

/// The command status. `tracking_stale`: targets fall back to the URDF `pelvis` frame.
pub fn commands_status(node: &str, s: &CommandStats, tracking_stale: bool) -> DiagnosticStatus {
    let (level, message) = if s.last_was_malformed {
        (WARN, format!("malformed message on {}", s.last_malformed))
    } else if s.last_was_rejected {
        (WARN, format!("command rejected: {}", s.last_rejection))
    } else if s.targets.failing() {
        (
            WARN,
            format!(
                "foot target not sent: a subscriber is not acknowledging ({} not sent)",
                s.targets.not_sent
            ),
        )
    } else if s.accepted == 0 {
        (OK, "no command yet".to_owned())
    } else {
        (OK, "last command accepted".to_owned())
    };
    let values = vec![
        kv("accepted", s.accepted),
        kv("rejected", s.rejected),
        kv("stale", tracking_stale),
        kv("last_rejection", &s.last_rejection),
        kv("not_sent", s.targets.not_sent),
        kv("writer_resets", s.targets.resets),
        kv("malformed_desired_joint_angles", s.malformed[0]),
        kv("malformed_desired_joint_states", s.malformed[1]),
        kv("last_malformed", &s.last_malformed),
    ];
    status(node, COMMANDS, level, message, values)
}

/// Sends of the tracking outputs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackingOutputs {
    /// `model_error` (`leg_msgs/msg/ModelError`).
    pub model_error: SendStats,
    /// `joint_states` (`sensor_msgs/msg/JointState`).
    pub joint_states: SendStats,
    /// `/tf` (`tf2_msgs/msg/TFMessage`).
    pub tf: SendStats,
}

/// The tracking status: WARN while any body is stale, ERROR while the latest pose or
/// sample was refused (NaN, non-unit quaternion, degenerate geometry), WARN while a time
/// fault or malformed message is recent (`fault`: see
/// [`super::tracking::FAULT_WARN_FOR`]), else OK. Every kind of fault has its count.
pub fn tracking_status(
    node: &str,
    c: &TrackingCounts,
    stale: [bool; 3],
    last_invalid: bool,
    fault: bool,
    outputs: &TrackingOutputs,
) -> DiagnosticStatus {
    let names = ["pelvis", "femur", "tibia"];
    let stale_names: Vec<&str> = names
        .iter()
        .zip(stale)
        .filter(|(_, s)| *s)
        .map(|(n, _)| *n)
        .collect();
    let (level, message) = if !stale_names.is_empty() {
        // A body whose poses are all refused is stale too: say why.
        let why = if fault {
            format!("; {}", c.last_fault)
        } else {
            String::new()
        };
        (WARN, format!("stale: {}{why}", stale_names.join(", ")))
    } else if last_invalid {
        (ERROR, format!("pose refused: {}", c.last_rejection))
    } else if fault {
        (WARN, c.last_fault.clone())
    } else if outputs.model_error.failing() {
        (
            WARN,
            format!(
                "model_error not sent: a subscriber is not acknowledging ({} not sent)",
                outputs.model_error.not_sent
            ),
        )
    } else {
        (OK, "tracking fresh".to_owned())
    };
    let values = vec![
        kv("accepted", c.measured),
        kv("rejected", c.rejected),
        kv("stale", stale_names.join(",")),
        kv("last_rejection", &c.last_rejection),
        kv("stale_events", c.stale_events),
        kv("stale_samples", c.stale_samples),
        kv("unpaired", c.unpaired),
        kv("out_of_order", c.out_of_order),
        kv("future_stamps", c.future_stamps),
        kv("past_stamps", c.past_stamps),
        kv("zero_stamps", c.zero_stamps),
        kv("duplicate_stamps", c.duplicate_stamps),
        kv("clock_steps", c.clock_steps),
        kv("frame_id_too_long", c.frame_id_too_long),
        kv("queue_full", c.queue_full),
        kv("outside_workspace", c.outside_workspace),
        kv("femur_length_mismatch", c.femur_length_mismatch),
        kv("tibia_length_mismatch", c.tibia_length_mismatch),
        kv("malformed_pelvis", c.malformed[0]),
        kv("malformed_femur", c.malformed[1]),
        kv("malformed_tibia", c.malformed[2]),
        kv("last_fault", &c.last_fault),
        kv("not_sent", outputs.model_error.not_sent),
        kv("joint_states_not_sent", outputs.joint_states.not_sent),
        kv("tf_not_sent", outputs.tf.not_sent),
    ];
    status(node, TRACKING, level, message, values)
}

/// How far the learning is, for [`calibration_status`].
#[derive(Debug, Clone, PartialEq)]
pub struct Learning {
    /// Tracking samples learned from.
    pub samples: u64,
    /// Samples the knee curves refused as outliers.
    pub outliers: u64,
    /// Whether the estimate can be applied, or why not.
    pub applicable: Result<(), String>,
}

/// The calibration status: learning off, or how far the learning is (OK either way:
/// an estimate that cannot be applied yet is not a fault).
pub fn calibration_status(node: &str, learning: Option<Learning>) -> DiagnosticStatus {
    let (message, values) = match learning {
        None => (
            "learning off (coupling.learn false)".to_owned(),
            vec![kv("learning", false)],
        ),
        Some(Learning {
            samples: n,
            outliers,
            applicable,
        }) => {
            let mut values = vec![
                kv("learning", true),
                kv("samples", n),
                kv("outliers", outliers),
                kv("applicable", applicable.is_ok()),
            ];
            let message = match applicable {
                Ok(()) => format!(
                    "learning: {n} samples, {outliers} outliers; the estimate can be applied \
                     (~/apply_calibration)"
                ),
                Err(why) => {
                    let m = format!(
                        "learning: {n} samples, {outliers} outliers; not applicable: {why}"
                    );
                    values.push(kv("missing", why));
                    m
                }
            };
            (message, values)
        }
    };
    status(node, CALIBRATION, OK, message, values)
}

/// The last word of a node whose DDS threads have stopped (see [`super::dds_watch`]).
pub fn dds_lost_status(node: &str, why: &str) -> DiagnosticStatus {
    status(node, DDS, ERROR, why.to_owned(), Vec::new())
}

/// A `diagnostic_msgs/msg/DiagnosticArray` of `status`, stamped `stamp`.
pub fn array(stamp: Time, status: Vec<DiagnosticStatus>) -> DiagnosticArray {
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value<'a>(s: &'a DiagnosticStatus, key: &str) -> &'a str {
        &s.values.iter().find(|v| v.key == key).unwrap().value
    }

    #[test]
    fn the_shutdown_line_counts_every_kind() {
        let mut s = CommandStats::default();
        s.accept();
        s.accept();
        s.reject("knee_varus", "value NaN is not a finite number");
        s.malformed(0, "truncated");
        s.malformed(1, "truncated");
        s.malformed(1, "truncated");
        assert_eq!(
            s.to_string(),
            "commands accepted 2, rejected 1, malformed 3; foot targets not sent 0, writer resets 0"
        );
    }

    #[test]
    fn a_rejection_warns_until_a_command_is_accepted() {
        let mut s = CommandStats::default();
        assert_eq!(commands_status("leg_dh", &s, true).level, OK);
        s.reject("knee_varus", "value NaN is not a finite number");
        let st = commands_status("leg_dh", &s, true);
        assert_eq!(st.level, WARN);
        assert_eq!(value(&st, "rejected"), "1");
        assert!(value(&st, "last_rejection").starts_with("knee_varus:"));
        s.accept();
        let st = commands_status("leg_dh", &s, false);
        assert_eq!(st.level, OK);
        assert_eq!(value(&st, "accepted"), "1");
        assert_eq!(value(&st, "stale"), "false");
    }

    #[test]
    fn tracking_levels() {
        let c = TrackingCounts::default();
        let o = TrackingOutputs::default();
        assert_eq!(
            tracking_status("leg_dh", &c, [false, true, false], false, false, &o).level,
            WARN
        );
        assert_eq!(
            value(
                &tracking_status("leg_dh", &c, [false, true, false], false, false, &o),
                "stale"
            ),
            "femur"
        );
        assert_eq!(
            tracking_status("leg_dh", &c, [false; 3], true, false, &o).level,
            ERROR
        );
        assert_eq!(
            tracking_status("leg_dh", &c, [false; 3], false, false, &o).level,
            OK
        );
    }

    #[test]
    fn a_run_of_unsent_samples_is_reported_once_and_counted() {
        let mut s = SendStats::default();
        assert_eq!(s.sent(), None);
        assert!(s.not_sent(Instant::now()));
        assert!(!s.not_sent(Instant::now()));
        assert!(!s.not_sent(Instant::now()));
        assert_eq!(s.sent(), Some(3));
        assert_eq!(s.sent(), None);
        assert!(s.not_sent(Instant::now()));
        assert_eq!(s.not_sent, 4);
    }

    #[test]
    fn a_run_changes_the_state_at_its_start_and_its_end_only() {
        let mut s = SendStats::default();
        let t = Instant::now();
        assert_eq!(s.record(true, t), SendChange::None);
        assert_eq!(s.record(false, t), SendChange::StartedFailing);
        assert_eq!(s.record(false, t), SendChange::None);
        assert_eq!(s.record(false, t), SendChange::None);
        assert_eq!(s.record(true, t), SendChange::Recovered(3));
        assert_eq!(s.record(true, t), SendChange::None);
        assert_eq!(s.not_sent, 3);
    }

    #[test]
    fn a_writer_is_reset_only_after_a_run_has_lasted_long_enough() {
        let after = Duration::from_secs(5);
        let t0 = Instant::now();
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        let mut s = SendStats::default();
        assert!(!s.reset_due(at(100.0), after), "no run, no reset");
        s.not_sent(at(0.0));
        s.not_sent(at(4.9));
        assert!(!s.reset_due(at(4.9), after));
        assert!(s.reset_due(at(5.0), after));
        assert_eq!(s.resets, 1);
        // The replacement gets its own 5 s, counted from the reset.
        s.not_sent(at(9.9));
        assert!(!s.reset_due(at(9.9), after));
        assert!(s.reset_due(at(10.0), after));
        // A sample that goes out ends the run: nothing is due however long after.
        s.sent();
        assert!(!s.reset_due(at(1000.0), after));
        s.not_sent(at(1000.0));
        assert!(!s.reset_due(at(1004.0), after));
        assert_eq!((s.resets, s.not_sent), (2, 4));
    }

    #[test]
    fn unsent_outputs_warn_until_one_is_sent() {
        let mut c = CommandStats::default();
        c.accept();
        c.targets.not_sent(Instant::now());
        let st = commands_status("leg_dh", &c, false);
        assert_eq!(st.level, WARN);
        assert!(st.message.contains("not sent"), "{}", st.message);
        assert_eq!(value(&st, "not_sent"), "1");
        // A rejection names its field first; the unsent target is still counted.
        c.reject("knee_gap", "below its limit");
        assert!(commands_status("leg_dh", &c, false)
            .message
            .contains("knee_gap"));
        c.accept();
        c.targets.sent();
        let st = commands_status("leg_dh", &c, false);
        assert_eq!((st.level, value(&st, "not_sent")), (OK, "1"));

        let mut o = TrackingOutputs::default();
        o.model_error.not_sent(Instant::now());
        o.joint_states.not_sent(Instant::now());
        o.joint_states.not_sent(Instant::now());
        let st = tracking_status(
            "leg_dh",
            &TrackingCounts::default(),
            [false; 3],
            false,
            false,
            &o,
        );
        assert_eq!(st.level, WARN);
        assert_eq!(value(&st, "not_sent"), "1");
        assert_eq!(value(&st, "joint_states_not_sent"), "2");
        o.model_error.sent();
        let st = tracking_status(
            "leg_dh",
            &TrackingCounts::default(),
            [false; 3],
            false,
            false,
            &o,
        );
        assert_eq!(st.level, OK);
    }
}
