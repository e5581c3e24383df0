//! Reporting that cannot flood: at most one report per key (a rejection's field) per
//! period, and the count of those held back goes with the next one, so a 1 kHz stream
//! of one bad command costs one log line a second, not a thousand.

use std::time::{Duration, Instant};

/// At most one report per key per period, with the count held back in between.
#[derive(Debug)]
pub struct Throttle {
    period: Duration,
    /// (key, when last reported, held back since).
    keys: Vec<(&'static str, Instant, u64)>,
}

impl Throttle {
    /// A throttle reporting each key at most once per `period`.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            keys: Vec::new(),
        }
    }

    /// A new period, from the next occurrence on.
    pub fn set_period(&mut self, period: Duration) {
        self.period = period;
    }

    /// An occurrence of `key` at `now`: `Some(held back since the last report)` when it
    /// is to be reported, `None` when it is held back (and counted).
    pub fn report(&mut self, key: &'static str, now: Instant) -> Option<u64> {
        match self.keys.iter_mut().find(|(k, _, _)| *k == key) {
            None => {
                self.keys.push((key, now, 0));
                Some(0)
            }
            Some((_, last, held)) if now.saturating_duration_since(*last) >= self.period => {
                *last = now;
                Some(std::mem::take(held))
            }
            Some((_, _, held)) => {
                *held += 1;
                None
            }
        }
    }
}

/// The node's two throttles: log lines (with /rosout) per key and second, and immediate
/// /diagnostics per key and diagnostics period (the periodic message carries the rest).
#[derive(Debug)]
pub struct Reporter {
    log: Throttle,
    diagnostics: Throttle,
}

/// What one reportable event gives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Report {
    /// The line to log (and send to /rosout), with the count held back since the last.
    pub line: Option<String>,
    /// Publish /diagnostics now.
    pub diagnostics: bool,
}

impl Reporter {
    /// One log line per key a second; one immediate /diagnostics per key and `period`.
    pub fn new(period: Duration) -> Self {
        Self {
            log: Throttle::new(Duration::from_secs(1)),
            diagnostics: Throttle::new(period),
        }
    }

    /// The diagnostics period changed.
    pub fn set_period(&mut self, period: Duration) {
        self.diagnostics.set_period(period);
    }

    /// `line` about `key` at `now`, if it is to be logged, with what was held back.
    pub fn line(&mut self, key: &'static str, line: &str, now: Instant) -> Option<String> {
        self.log.report(key, now).map(|held| {
            if held > 0 {
                format!("{line} ({held} more like it suppressed in the last second)")
            } else {
                line.to_owned()
            }
        })
    }

    /// An event that is logged and shown on /diagnostics at once (a refused command, a
    /// malformed message, a tracking fault).
    pub fn event(&mut self, key: &'static str, line: &str, now: Instant) -> Report {
        Report {
            line: self.line(key, line, now),
            diagnostics: self.diagnostics.report(key, now).is_some(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_event_is_logged_once_a_second_and_shown_once_a_period() {
        let mut r = Reporter::new(Duration::from_millis(250));
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        let first = r.event("max_foot_step", "rejected", ms(0));
        assert_eq!(first.line.as_deref(), Some("rejected"));
        assert!(first.diagnostics);
        let mut shown = 0;
        for n in 1..1000 {
            let e = r.event("max_foot_step", "rejected", ms(n));
            assert_eq!(e.line, None);
            shown += e.diagnostics as usize;
        }
        // At 250, 500 and 750 ms.
        assert_eq!(shown, 3);
        let e = r.event("max_foot_step", "rejected", ms(1000));
        assert_eq!(
            e.line.as_deref(),
            Some("rejected (999 more like it suppressed in the last second)")
        );
        // Another key is its own.
        assert!(r.event("procedure", "rejected", ms(1001)).diagnostics);
    }

    #[test]
    fn one_report_per_key_and_period_with_the_count_held_back() {
        let mut t = Throttle::new(Duration::from_secs(1));
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        assert_eq!(t.report("a", ms(0)), Some(0));
        // 1 kHz for the rest of the second: all held back.
        assert!((1..1000).all(|n| t.report("a", ms(n)).is_none()));
        // Another key is reported at once.
        assert_eq!(t.report("b", ms(500)), Some(0));
        assert_eq!(t.report("a", ms(1000)), Some(999));
        assert_eq!(t.report("a", ms(1001)), None);
        assert_eq!(t.report("a", ms(2001)), Some(1));
    }
}
