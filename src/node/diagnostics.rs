//! The node's `/diagnostics` content, without ROS: one status for the command path and
//! one for tracking, with the same keys in both (`accepted`, `rejected`, `stale`,
//! `last_rejection`) so a monitor can read either the same way.

use super::messages::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time};
use super::tracking::TrackingCounts;

pub const OK: u8 = 0;
pub const WARN: u8 = 1;
pub const ERROR: u8 = 2;

pub const COMMANDS_NAME: &str = "leg_dh: commands";
pub const TRACKING_NAME: &str = "leg_dh: tracking";
pub const HARDWARE_ID: &str = "leg_dh";

/// Command counters.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CommandStats {
    pub accepted: u64,
    pub rejected: u64,
    /// `field: reason` of the last rejection ("" before any).
    pub last_rejection: String,
    /// The most recent command was rejected (WARN until one is accepted).
    pub last_was_rejected: bool,
}

impl CommandStats {
    pub fn accept(&mut self) {
        self.accepted += 1;
        self.last_was_rejected = false;
    }

    pub fn reject(&mut self, field: &str, reason: &str) {
        self.rejected += 1;
        self.last_was_rejected = true;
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

/// The command status. `tracking_stale`: targets fall back to the URDF `pelvis` frame.
pub fn commands_status(s: &CommandStats, tracking_stale: bool) -> DiagnosticStatus {
    let (level, message) = if s.last_was_rejected {
        (WARN, format!("command rejected: {}", s.last_rejection))
    } else if s.accepted == 0 {
        (OK, "no command yet".to_owned())
    } else {
        (OK, "last command accepted".to_owned())
    };
    DiagnosticStatus {
        level,
        name: COMMANDS_NAME.into(),
        message,
        hardware_id: HARDWARE_ID.into(),
        values: vec![
            kv("accepted", s.accepted),
            kv("rejected", s.rejected),
            kv("stale", tracking_stale),
            kv("last_rejection", &s.last_rejection),
        ],
    }
}

/// The tracking status: WARN while any body is stale, ERROR while the latest pose or
/// sample was refused (NaN, non-unit quaternion, degenerate geometry), else OK.
pub fn tracking_status(
    c: &TrackingCounts,
    stale: [bool; 3],
    last_invalid: bool,
) -> DiagnosticStatus {
    let names = ["pelvis", "femur", "tibia"];
    let stale_names: Vec<&str> = names
        .iter()
        .zip(stale)
        .filter(|(_, s)| *s)
        .map(|(n, _)| *n)
        .collect();
    let (level, message) = if !stale_names.is_empty() {
        (WARN, format!("stale: {}", stale_names.join(", ")))
    } else if last_invalid {
        (ERROR, format!("pose refused: {}", c.last_rejection))
    } else {
        (OK, "tracking fresh".to_owned())
    };
    DiagnosticStatus {
        level,
        name: TRACKING_NAME.into(),
        message,
        hardware_id: HARDWARE_ID.into(),
        values: vec![
            kv("accepted", c.measured),
            kv("rejected", c.rejected),
            kv("stale", stale_names.join(",")),
            kv("last_rejection", &c.last_rejection),
            kv("stale_events", c.stale_events),
            kv("stale_samples", c.stale_samples),
            kv("unpaired", c.unpaired),
            kv("out_of_order", c.out_of_order),
        ],
    }
}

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
    fn a_rejection_warns_until_a_command_is_accepted() {
        let mut s = CommandStats::default();
        assert_eq!(commands_status(&s, true).level, OK);
        s.reject("knee_varus", "value NaN is not a finite number");
        let st = commands_status(&s, true);
        assert_eq!(st.level, WARN);
        assert_eq!(value(&st, "rejected"), "1");
        assert!(value(&st, "last_rejection").starts_with("knee_varus:"));
        s.accept();
        let st = commands_status(&s, false);
        assert_eq!(st.level, OK);
        assert_eq!(value(&st, "accepted"), "1");
        assert_eq!(value(&st, "stale"), "false");
    }

    #[test]
    fn tracking_levels() {
        let c = TrackingCounts::default();
        assert_eq!(tracking_status(&c, [false, true, false], false).level, WARN);
        assert_eq!(
            value(&tracking_status(&c, [false, true, false], false), "stale"),
            "femur"
        );
        assert_eq!(tracking_status(&c, [false; 3], true).level, ERROR);
        assert_eq!(tracking_status(&c, [false; 3], false).level, OK);
    }
}
