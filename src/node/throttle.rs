//! Reporting that cannot flood: at most one report per key (a rejection's field) per
//! period, and the count of those held back goes with the next one, so a 1 kHz stream
//! of one bad command costs one log line a second, not a thousand.

use std::time::{Duration, Instant};

#[derive(Debug)]
pub struct Throttle {
    period: Duration,
    /// (key, when last reported, held back since).
    keys: Vec<(&'static str, Instant, u64)>,
}

impl Throttle {
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            keys: Vec::new(),
        }
    }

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

#[cfg(test)]
mod tests {
    use super::*;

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
