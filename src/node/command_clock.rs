//! Command stamps, judged against their arrival relative to the command stream (both
//! command topics are one stream: they drive one target).
//!
//! The controller's clock need not be ours, so a stamp is never compared with our clock
//! directly. Its offset (stamp minus arrival on our monotonic clock) is compared with the
//! stream's reference: the largest offset of the accepted commands, that is their least
//! delayed one, allowed to fall by [`DRIFT`] of the time since (two clocks drift apart).
//! A command more than `command_max_delay` behind it was delayed in the network or in a
//! backlog (a frozen node reads at thaw what was queued meanwhile) and is refused, as is
//! a stamp not after the previous accepted command's, a zero stamp and an invalid one.
//!
//! A stamp more than [`MAX_AHEAD`] ahead of the reference is refused too, so one wild
//! stamp cannot become the reference and lock every later command out; when
//! [`STEP_CONFIRM`] commands in a row agree on a new offset that far ahead, the
//! controller's clock stepped and the stream starts again there.
//!
//! After `command_max_delay` of silence on both clocks (nothing arrived, and the stamp is
//! not the continuation of the last one seen) the stream starts again: the first command
//! sets the reference and the motion limits judge it as any other. A backlog is not
//! silence: its stamps continue the last one seen, however late they arrive.

use std::time::{Duration, Instant};

use super::messages::Time;

/// How fast the reference offset may fall (s per s): 1000 ppm, ten times a free-running
/// crystal and twice the fastest NTP slew.
pub const DRIFT: f64 = 1e-3;

/// Largest jump ahead of the reference a stamp may make (the tracking streams' rule).
pub const MAX_AHEAD: Duration = super::tracking::MAX_STAMP_JUMP;

/// Commands in a row, each ahead by more than [`MAX_AHEAD`] and agreeing among themselves
/// within `command_max_delay`, that make a clock step rather than wild stamps.
pub const STEP_CONFIRM: u32 = 3;

/// Why a command's stamp was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StampError {
    /// `nanosec` is 1e9 or more.
    #[error("header.stamp: nanosec {0} is not below 1e9")]
    Nanosec(u32),
    /// A zero stamp: the command is not stamped.
    #[error("header.stamp: zero (not stamped)")]
    Zero,
    /// A stamp before the epoch.
    #[error("header.stamp: {sec} s is before the epoch")]
    Negative {
        /// The stamp's `sec`.
        sec: i32,
    },
    /// The stamp is not after the previous accepted command's (repeated or backwards).
    #[error("header.stamp: {stamp} is not after the previous accepted command's {previous} (repeated or backwards)")]
    NotAfter {
        /// The stamp, in seconds as text.
        stamp: String,
        /// The previous accepted command's stamp, in seconds as text.
        previous: String,
    },
    /// The command arrived more than `command_max_delay` later than the stream's do.
    #[error("command_max_delay: the command arrived {behind:.3} s later than the stream's commands do (stale: delayed in the network or a backlog), more than command_max_delay {limit} s")]
    Stale {
        /// How much later than the stream's commands the command arrived (s).
        behind: f64,
        /// `command_max_delay` (s).
        limit: f64,
    },
    /// The stamp is more than [`MAX_AHEAD`] ahead of the stream's commands.
    #[error("header.stamp: {ahead:.3} s ahead of the stream's commands, more than {limit} s (a wild stamp; {STEP_CONFIRM} in a row that agree are taken as a clock step)")]
    Ahead {
        /// How far ahead of the stream's commands the stamp is (s).
        ahead: f64,
        /// [`MAX_AHEAD`] (s).
        limit: f64,
    },
}

/// A stamp that passed: what [`CommandClock::accept`] records once its target went out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judged {
    stamp_ns: i64,
    offset_ns: i64,
    /// The command starts the stream again.
    restart: bool,
}

#[derive(Debug, Clone, Copy)]
struct Stream {
    /// The reference offset (ns) and when it was set.
    reference_ns: i64,
    at: Instant,
    last_stamp_ns: i64,
}

/// The command stream's stamp rules: the reference offset between command stamps and
/// their arrival, and the last stamps seen.
#[derive(Debug, Clone, Default)]
pub struct CommandClock {
    /// Offsets are measured from the first arrival.
    base: Option<Instant>,
    /// The last command seen, accepted or not: (stamp, arrival).
    last_seen: Option<(i64, Instant)>,
    stream: Option<Stream>,
    /// The run of commands ahead of the reference: (length, offset of the last).
    ahead: (u32, i64),
}

fn show(ns: i64) -> String {
    format!(
        "{}.{:09} s",
        ns.div_euclid(1_000_000_000),
        ns.rem_euclid(1_000_000_000)
    )
}

fn nanos(d: Duration) -> i64 {
    i64::try_from(d.as_nanos()).unwrap_or(i64::MAX)
}

impl CommandClock {
    /// A clock with no command seen: the first command starts the stream.
    pub fn new() -> Self {
        Self::default()
    }

    fn arrival_ns(&mut self, now: Instant) -> i64 {
        let base = *self.base.get_or_insert(now);
        nanos(now.saturating_duration_since(base))
    }

    /// The reference at `now`, after the allowed drift.
    fn reference(s: &Stream, now: Instant) -> i64 {
        let fall = DRIFT * now.saturating_duration_since(s.at).as_secs_f64() * 1e9;
        s.reference_ns.saturating_sub(fall as i64)
    }

    /// Judges a command's stamp on its arrival at `now`. Records only that a command was
    /// seen; the stream moves on in [`accept`](Self::accept).
    pub fn judge(
        &mut self,
        stamp: Time,
        now: Instant,
        max_delay: Duration,
    ) -> Result<Judged, StampError> {
        if stamp.nanosec >= 1_000_000_000 {
            return Err(StampError::Nanosec(stamp.nanosec));
        }
        if stamp.sec < 0 {
            return Err(StampError::Negative { sec: stamp.sec });
        }
        if stamp.is_zero() {
            return Err(StampError::Zero);
        }
        let stamp_ns = stamp.to_nanos();
        let offset_ns = stamp_ns.saturating_sub(self.arrival_ns(now));
        let d = nanos(max_delay);
        let silence = self.last_seen.is_none_or(|(s, at)| {
            now.saturating_duration_since(at) > max_delay
                && (stamp_ns.saturating_sub(s) > d || stamp_ns < s)
        });
        self.last_seen = Some((stamp_ns, now));
        let fresh = Judged {
            stamp_ns,
            offset_ns,
            restart: true,
        };
        if silence {
            // The old stream is over whether or not this command is published.
            self.stream = None;
        }
        let Some(s) = self.stream else {
            self.ahead = (0, 0);
            return Ok(fresh);
        };
        if stamp_ns <= s.last_stamp_ns {
            return Err(StampError::NotAfter {
                stamp: show(stamp_ns),
                previous: show(s.last_stamp_ns),
            });
        }
        let reference = Self::reference(&s, now);
        let behind = reference.saturating_sub(offset_ns);
        if behind > d {
            return Err(StampError::Stale {
                behind: behind as f64 * 1e-9,
                limit: max_delay.as_secs_f64(),
            });
        }
        let ahead = offset_ns.saturating_sub(reference);
        if ahead > nanos(MAX_AHEAD) {
            let (run, last) = self.ahead;
            let run = if run > 0 && offset_ns.saturating_sub(last).abs() <= d {
                run + 1
            } else {
                1
            };
            self.ahead = (run, offset_ns);
            if run >= STEP_CONFIRM {
                self.ahead = (0, 0);
                self.stream = None;
                return Ok(fresh);
            }
            return Err(StampError::Ahead {
                ahead: ahead as f64 * 1e-9,
                limit: MAX_AHEAD.as_secs_f64(),
            });
        }
        self.ahead = (0, 0);
        Ok(Judged {
            restart: false,
            ..fresh
        })
    }

    /// The command judged `j` on its arrival at `at` was published.
    pub fn accept(&mut self, j: &Judged, at: Instant) {
        let reference_ns = match self.stream.filter(|_| !j.restart) {
            Some(s) => Self::reference(&s, at).max(j.offset_ns),
            None => j.offset_ns,
        };
        self.stream = Some(Stream {
            reference_ns,
            at,
            last_stamp_ns: j.stamp_ns,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const D: Duration = Duration::from_millis(100);

    fn t(ns: i64) -> Time {
        Time::from_nanos(ns)
    }

    /// Sends `stamp` arriving at `at`; accepted ones are published.
    fn send(c: &mut CommandClock, stamp: i64, at: Instant) -> Result<(), StampError> {
        let j = c.judge(t(stamp), at, D)?;
        c.accept(&j, at);
        Ok(())
    }

    const MS: i64 = 1_000_000;

    #[test]
    fn invalid_stamps_are_refused_before_anything_else() {
        let mut c = CommandClock::new();
        let now = Instant::now();
        let bad = Time {
            sec: 1,
            nanosec: 4_000_000_000,
        };
        assert_eq!(
            c.judge(bad, now, D),
            Err(StampError::Nanosec(4_000_000_000))
        );
        assert_eq!(c.judge(Time::default(), now, D), Err(StampError::Zero));
        let before = Time {
            sec: -1,
            nanosec: 0,
        };
        assert_eq!(
            c.judge(before, now, D),
            Err(StampError::Negative { sec: -1 })
        );
        assert!(c.judge(t(5), now, D).is_ok());
    }

    #[test]
    fn a_stamp_not_after_the_last_accepted_is_refused() {
        let mut c = CommandClock::new();
        let t0 = Instant::now();
        let s0 = 5_000 * MS;
        send(&mut c, s0, t0).unwrap();
        let at = t0 + Duration::from_millis(10);
        assert!(matches!(
            c.judge(t(s0), at, D),
            Err(StampError::NotAfter { .. })
        ));
        // One second backwards, a moment later.
        assert!(matches!(
            c.judge(t(s0 - 1_000 * MS), at, D),
            Err(StampError::NotAfter { .. })
        ));
        send(&mut c, s0 + 10 * MS, at).unwrap();
    }

    #[test]
    fn a_command_later_than_the_stream_by_more_than_the_delay_is_stale() {
        let mut c = CommandClock::new();
        let t0 = Instant::now();
        // A 100 Hz stream with 1 ms of network delay on the controller's clock, 7 s ahead
        // of ours.
        for k in 0..100i64 {
            let at = t0 + Duration::from_millis(10 * k as u64 + 1);
            send(&mut c, 7_000 * MS + 10 * MS * k, at).unwrap();
        }
        // The next one arrives 150 ms late: refused, 150 ms behind.
        let at = t0 + Duration::from_millis(1_000 + 1 + 150);
        match c.judge(t(7_000 * MS + 1_000 * MS), at, D) {
            Err(StampError::Stale { behind, limit }) => {
                assert!((behind - 0.150).abs() < 1e-3, "{behind}");
                assert_eq!(limit, 0.1);
            }
            r => panic!("{r:?}"),
        }
        // 90 ms late is within the delay.
        let at = t0 + Duration::from_millis(1_010 + 1 + 90);
        assert!(c.judge(t(7_000 * MS + 1_010 * MS), at, D).is_ok());
    }

    #[test]
    fn a_backlog_after_a_freeze_is_refused_and_the_live_stream_goes_on() {
        // A 100 Hz stream; the node is frozen for 2 s and reads the 200 queued commands at
        // thaw within 5 ms. Only those sent within the last 100 ms before thaw pass.
        let mut c = CommandClock::new();
        let t0 = Instant::now();
        let stamp = |k: i64| 1_000 * MS + 10 * MS * k;
        for k in 0..100 {
            send(&mut c, stamp(k), t0 + Duration::from_millis(10 * k as u64)).unwrap();
        }
        let thaw = t0 + Duration::from_millis(990 + 2_000);
        let mut passed = Vec::new();
        for k in 100..300 {
            let at = thaw + Duration::from_micros(25 * (k - 100) as u64);
            if let Ok(j) = c.judge(t(stamp(k)), at, D) {
                c.accept(&j, at);
                passed.push(k);
            }
        }
        // Command k was sent 2990 ms − 10 k ms before thaw... it passes when that is
        // within 100 ms (less the few µs it took to read).
        assert!(!passed.is_empty() && passed.len() <= 11, "{passed:?}");
        assert!(passed.iter().all(|k| *k >= 289), "{passed:?}");
        // The live stream after the backlog.
        let at = thaw + Duration::from_millis(10);
        send(&mut c, stamp(300), at).unwrap();
    }

    #[test]
    fn silence_on_both_clocks_starts_the_stream_again() {
        let mut c = CommandClock::new();
        let t0 = Instant::now();
        send(&mut c, 50_000 * MS, t0).unwrap();
        // A restarted controller whose clock is 40 s behind, after 200 ms of silence.
        let at = t0 + Duration::from_millis(200);
        send(&mut c, 10_000 * MS, at).unwrap();
        // From there on the new stream is the reference.
        let at = at + Duration::from_millis(300);
        assert!(matches!(
            c.judge(t(10_000 * MS + 10 * MS), at, D),
            Err(StampError::Stale { .. })
        ));
        send(&mut c, 10_000 * MS + 300 * MS, at).unwrap();
    }

    #[test]
    fn one_wild_stamp_ahead_is_refused_and_three_that_agree_are_a_clock_step() {
        let mut c = CommandClock::new();
        let t0 = Instant::now();
        let ms = |k: u64| t0 + Duration::from_millis(k);
        send(&mut c, 1_000 * MS, ms(0)).unwrap();
        assert!(matches!(
            c.judge(t(1_000_000 * MS), ms(10), D),
            Err(StampError::Ahead { .. })
        ));
        // The stream goes on as if it had not come.
        send(&mut c, 1_020 * MS, ms(20)).unwrap();
        // The controller's clock steps 1 h forward.
        let h = 3_600_000 * MS;
        for k in 0..2 {
            assert!(matches!(
                c.judge(t(h + 1_030 * MS + 10 * MS * k), ms(30 + 10 * k as u64), D),
                Err(StampError::Ahead { .. })
            ));
        }
        send(&mut c, h + 1_050 * MS, ms(50)).unwrap();
        send(&mut c, h + 1_060 * MS, ms(60)).unwrap();
    }

    #[test]
    fn the_reference_follows_a_slow_clock_within_the_drift() {
        // The controller's clock runs 500 ppm slow: over 10 min its offset falls 300 ms,
        // three times the delay, and every command still passes.
        let mut c = CommandClock::new();
        let t0 = Instant::now();
        for k in 0..60_000u64 {
            let ours = 10 * MS * k as i64;
            let theirs = ours - ours / 2_000;
            let at = t0 + Duration::from_millis(10 * k);
            send(&mut c, 1_000 * MS + theirs, at).unwrap_or_else(|e| panic!("{k}: {e}"));
        }
    }
}
