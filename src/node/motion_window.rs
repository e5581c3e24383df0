//! The motion limits over every window of published foot targets.
//!
//! A controller following the target stream holds each target from its arrival until the
//! next one is published. For any two instants `s < t` within the last `motion_window`,
//! the held target may move at most `max_foot_step + max_foot_speed · (t − s)` and turn at
//! most `max_foot_rotation_step + max_foot_angular_speed · (t − s)`. A candidate arriving
//! at `t` is therefore checked against every target `i` held within the window, with `s`
//! the instant `i` stopped being held (the tightest instant of its hold); against the
//! target held now that is the step limit alone. A pause earns no credit: after one, a
//! burst moves one step in all.
//!
//! The check is exact with a bounded, allocation-free history. A held target `i` whose
//! successor `j` moved from it within the pure rates (`|p_j − p_i| ≤ v·(s_j − s_i)`, and
//! likewise for the turn) can never bind again: by the triangle inequality any candidate
//! within `j`'s bound is within `i`'s. Such targets are dropped when the next target is
//! committed, so a stream slower than the limits keeps a few entries, and only a stream
//! at the speed limit itself fills the window.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use nalgebra::{IsometryMatrix3, Rotation3, Vector3};

use crate::params::MotionLimits;

/// Targets held within the window that the history keeps. It fills only with a stream
/// that moves at the speed limit itself, not dominated by any later target: 16 s of a
/// 1 kHz stream, past the longest `motion_window` (10 s). Once full, a candidate that
/// would have to be kept as well is refused, never judged against less.
pub const HISTORY: usize = 16_384;

/// The angle of `a⁻¹·b`, from its sine and cosine: `acos` of the trace alone turns
/// rounding above 1 into NaN for two equal rotations, and loses precision near 0.
pub fn angle_between(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    let m = a.rotation_to(b).into_inner();
    let sin = 0.5
        * Vector3::new(
            m[(2, 1)] - m[(1, 2)],
            m[(0, 2)] - m[(2, 0)],
            m[(1, 0)] - m[(0, 1)],
        )
        .norm();
    let cos = 0.5 * (m.trace() - 1.0);
    sin.atan2(cos)
}

/// A target that is no longer held, and the instant it stopped being held.
#[derive(Debug, Clone, Copy)]
struct Past {
    target: IsometryMatrix3<f64>,
    until: Instant,
    /// An upper bound of the angle between this target and the one held now: exact when
    /// it was last computed, else carried from one held target to the next by the
    /// triangle inequality. Most checks then need no rotation of their own.
    turn: f64,
}

/// Which bound a candidate broke, and by how much.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Breach {
    /// Farther than `max_foot_step` from the target held now.
    Step {
        /// Distance to the held target (m).
        distance: f64,
    },
    /// More than `max_foot_rotation_step` from the target held now.
    Rotation {
        /// Angle to the held target (rad).
        angle: f64,
    },
    /// Farther than `max_foot_step + max_foot_speed · seconds` from the target that was
    /// held until `seconds` ago.
    Speed {
        /// Distance to that target (m).
        distance: f64,
        /// Time since that target stopped being the held one (s, arrival time).
        seconds: f64,
        /// The distance allowed after that time (m).
        allowed: f64,
    },
    /// Likewise for the turn.
    AngularSpeed {
        /// Angle to that target (rad).
        angle: f64,
        /// Time since that target stopped being the held one (s, arrival time).
        seconds: f64,
        /// The angle allowed after that time (rad).
        allowed: f64,
    },
    /// The history is full of targets that all still bind (see [`HISTORY`]).
    Full,
}

/// The published targets the window rule judges a candidate against.
#[derive(Debug, Clone)]
pub struct MotionWindow {
    /// The target held now and its arrival.
    held: Option<(IsometryMatrix3<f64>, Instant)>,
    /// Earlier targets that may still bind, oldest first; allocated once.
    past: VecDeque<Past>,
}

impl Default for MotionWindow {
    fn default() -> Self {
        Self {
            held: None,
            past: VecDeque::with_capacity(HISTORY),
        }
    }
}

/// `|a − b|` and the angle between them.
fn apart(a: &IsometryMatrix3<f64>, b: &IsometryMatrix3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        angle_between(&a.rotation, &b.rotation),
    )
}

/// A NaN breaks every bound.
fn over(x: f64, bound: f64) -> bool {
    x.is_nan() || x > bound
}

impl MotionWindow {
    /// An empty window: no target held.
    pub fn new() -> Self {
        Self::default()
    }

    /// The target held now, if any was published.
    pub fn held(&self) -> Option<IsometryMatrix3<f64>> {
        self.held.map(|(t, _)| t)
    }

    /// How many earlier targets may still bind.
    pub fn len(&self) -> usize {
        self.past.len()
    }

    /// No target held and none that may still bind.
    pub fn is_empty(&self) -> bool {
        self.past.is_empty() && self.held.is_none()
    }

    /// Whether `c`, arriving at `t`, keeps every window within the limits. Changes
    /// nothing.
    pub fn check(
        &self,
        c: &IsometryMatrix3<f64>,
        t: Instant,
        l: &MotionLimits,
        window: Duration,
    ) -> Result<(), Breach> {
        let Some((held, _)) = &self.held else {
            return Ok(());
        };
        let (distance, angle) = apart(c, held);
        if over(distance, l.max_foot_step) {
            return Err(Breach::Step { distance });
        }
        if over(angle, l.max_foot_rotation_step) {
            return Err(Breach::Rotation { angle });
        }
        let mut kept = 0;
        for p in &self.past {
            let age = t.saturating_duration_since(p.until);
            if age >= window {
                continue;
            }
            let j = judge(c, p, angle, age.as_secs_f64(), l)?;
            kept += usize::from(!j.dominated);
        }
        // The target held now joins the past unless `c` equals it.
        if kept + 1 > HISTORY && (distance, angle) != (0.0, 0.0) {
            return Err(Breach::Full);
        }
        Ok(())
    }

    /// `c`, which arrived at `t` and passed [`check`](Self::check), was published: it is
    /// held from now on, and the target held until now joins the past.
    pub fn commit(
        &mut self,
        c: IsometryMatrix3<f64>,
        t: Instant,
        l: &MotionLimits,
        window: Duration,
    ) {
        let Some((held, _)) = self.held.take() else {
            self.held = Some((c, t));
            return;
        };
        let (distance, angle) = apart(&c, &held);
        self.past.retain_mut(|p| {
            let age = t.saturating_duration_since(p.until);
            if age >= window {
                return false;
            }
            // A breach here is unreachable after a passing check; such a target binds.
            let j = judge(&c, p, angle, age.as_secs_f64(), l).unwrap_or(Judged {
                dominated: false,
                turn: p.turn + angle,
            });
            p.turn = j.turn;
            !j.dominated
        });
        // The target held until now is dominated only by an equal one.
        if (distance, angle) != (0.0, 0.0) {
            if self.past.len() == HISTORY {
                // Unreachable after a passing check; the oldest binds least.
                self.past.pop_front();
            }
            self.past.push_back(Past {
                target: held,
                until: t,
                turn: angle,
            });
        }
        self.held = Some((c, t));
    }
}

/// What one earlier target makes of a candidate.
struct Judged {
    /// It can never bind again once the candidate is held (see [`judge`]).
    dominated: bool,
    /// The bound of its angle from the candidate (exact if it had to be computed).
    turn: f64,
}

/// Judges candidate `c` against `p`, held until `seconds` before; `held_turn` is `c`'s
/// angle from the target held now. `p` is dominated when `c` moved from it within the
/// pure rates: by the triangle inequality any later candidate within `c`'s bound is then
/// within `p`'s (`c`'s own hold ends at its arrival or later, the conservative end).
fn judge(
    c: &IsometryMatrix3<f64>,
    p: &Past,
    held_turn: f64,
    seconds: f64,
    l: &MotionLimits,
) -> Result<Judged, Breach> {
    let distance = (c.translation.vector - p.target.translation.vector).norm();
    let allowed = l.max_foot_step + l.max_foot_speed * seconds;
    if over(distance, allowed) {
        return Err(Breach::Speed {
            distance,
            seconds,
            allowed,
        });
    }
    let allowed = l.max_foot_rotation_step + l.max_foot_angular_speed * seconds;
    let moved_within = distance <= l.max_foot_speed * seconds;
    let mut turn = p.turn + held_turn;
    // The exact angle only where the bound cannot decide: a possible breach, or a target
    // whose translation is already dominated.
    if turn > allowed || moved_within {
        turn = angle_between(&p.target.rotation, &c.rotation);
        if over(turn, allowed) {
            return Err(Breach::AngularSpeed {
                angle: turn,
                seconds,
                allowed,
            });
        }
    }
    Ok(Judged {
        dominated: moved_within && turn <= l.max_foot_angular_speed * seconds,
        turn,
    })
}
