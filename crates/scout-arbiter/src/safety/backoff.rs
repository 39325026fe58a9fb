//! Back-off: backing slowly out of a spot with no room to turn, into what the robot knows
//! is free behind it.
//!
//! The scanner cannot look behind, so the robot backs only into what it saw lately, straight
//! back along its own trail, or along the arc to a pose of that trail (it drove in turning,
//! so its way out is curved). One episode is bounded by `safety.backoff_max_m` of backing,
//! however the forward steps in between (creeping, a command that passes) bring it back to
//! where it began: that is the back-off/creep ping-pong. It ends only on real progress.

use crate::desire::{Desire, V_MIN, clamp_abs};
use crate::geometry::Pose;
use crate::guard::{Guard, Obstacles};
use crate::memory::Odometry;
use scout_types::{Behaviour, Stamp};

/// Extra distance the path behind must be free for when backing away, m.
pub const BACKOFF_LOOK_M: f64 = 0.10;
/// Turn rate mixed into a back-off arc, rad/s.
pub const BACKOFF_TURN: f64 = 0.4;
/// A back-off episode ends once the robot is this far from where it began (or
/// `backoff_max_m` + 0.2 m when that is more): it got out of the spot, not just back into it.
const BACKOFF_CLEAR_M: f64 = 0.6;
/// A back-off episode also ends after this long without backing, s.
const BACKOFF_QUIET_S: f64 = 5.0;
/// Backing along the trail aims at a pose of it this far away, m…
const TRAIL_NEAR_M: f64 = 0.15;
const TRAIL_FAR_M: f64 = 0.5;
/// …held at most this far from the current heading, rad.
const TRAIL_MAX_TURN_RAD: f64 = 0.6;

/// One back-off episode: the path backed since it began.
#[derive(Debug, Clone, Copy)]
struct Episode {
    start: Pose,
    backed: f64,
    /// `odom.travelled()` when the last command was decided.
    mark: f64,
    /// Whether that command was a back-off (what it drove counts as backed).
    backing: bool,
    last_backoff: Stamp,
}

/// What the back-off needs to know of the rest of the robot for one decision.
#[derive(Clone, Copy)]
pub struct Situation<'a> {
    pub odom: &'a Odometry,
    /// Whether the region behind was in the scanner's view lately (asked only when needed:
    /// it looks through a minute of scans).
    pub rear_seen: &'a dyn Fn() -> bool,
    pub speed: f64,
    pub max_m: f64,
    pub now: Stamp,
}

/// The back-off episode in progress, if any.
#[derive(Debug, Clone, Default)]
pub struct Backoff {
    episode: Option<Episode>,
}

impl Backoff {
    /// Ends the episode (a stop, or a layer that does not back off, decided).
    pub fn end(&mut self) {
        self.episode = None;
    }

    /// Books what the previous command drove against the episode, and ends the episode on
    /// real progress: clear of its start by [`BACKOFF_CLEAR_M`] (beyond the budget itself),
    /// or [`BACKOFF_QUIET_S`] without backing.
    pub fn account(&mut self, odom: &Odometry, max_m: f64, now: Stamp) {
        let Some(ep) = self.episode.as_mut() else {
            return;
        };
        let travelled = odom.travelled();
        if ep.backing {
            ep.backed += (travelled - ep.mark).max(0.0);
        }
        ep.mark = travelled;
        ep.backing = false;
        let pose = odom.pose();
        let away = (pose.x - ep.start.x).hypot(pose.y - ep.start.y);
        let clear = BACKOFF_CLEAR_M.max(max_m + 0.2);
        let quiet = now.saturating_duration_since(ep.last_backoff).as_secs_f64();
        if away > clear || quiet > BACKOFF_QUIET_S {
            self.episode = None;
        }
    }

    /// The path backed in the current episode, m (0 when none is running).
    pub fn backed_so_far(&self) -> f64 {
        self.episode.map_or(0.0, |ep| ep.backed)
    }

    /// Opens the episode (at the current pose) or extends it by the back-off just chosen.
    fn note(&mut self, odom: &Odometry, now: Stamp) {
        let pose = odom.pose();
        let travelled = odom.travelled();
        let ep = self.episode.get_or_insert(Episode {
            start: pose,
            backed: 0.0,
            mark: travelled,
            backing: false,
            last_backoff: now,
        });
        ep.backing = true;
        ep.mark = travelled;
        ep.last_backoff = now;
    }

    /// Backs away slowly from `d`, blocked because `why`, if the way behind is known and
    /// free (scan up to ±135° plus the memory, or the robot's own trail).
    pub fn try_backoff(
        &mut self,
        guard: &mut Guard,
        obs: &Obstacles,
        at: Situation,
        d: &Desire,
        why: &str,
    ) -> Option<Desire> {
        let backed = self.backed_so_far();
        let (b, max) = (at.speed, at.max_m);
        if b <= V_MIN || backed >= max {
            return None;
        }
        let seen = (at.rear_seen)();
        for w in [0.0, BACKOFF_TURN, -BACKOFF_TURN] {
            let sweep = guard.slow_sweep(-b, w, BACKOFF_LOOK_M);
            // The scanner cannot look behind: back only into what it saw lately, or straight
            // back along the robot's own trail.
            let known = seen || (w == 0.0 && at.odom.retraces(sweep.s.abs() + 0.05));
            if known && guard.check_sweep(obs, sweep).is_free() {
                self.note(at.odom, at.now);
                return Some(Desire {
                    v: -b,
                    w,
                    behaviour: Behaviour::BackOff,
                    reason: format!(
                        "{}; {why}: backing away ({backed:.2} of {max:.2} m this episode)",
                        d.reason
                    ),
                });
            }
        }
        // Straight back is blocked or unknown: back along the arc to a pose of the robot's
        // own trail. The body was there moments ago; the check keeps it off every point seen
        // or remembered since.
        let target = at
            .odom
            .trail_behind(TRAIL_NEAR_M, TRAIL_FAR_M, TRAIL_MAX_TURN_RAD)?;
        let d2 = target.x * target.x + target.y * target.y;
        let w = clamp_abs(-b * 2.0 * target.y / d2.max(1e-6), 2.0 * BACKOFF_TURN);
        let sweep = guard.slow_sweep(-b, w, BACKOFF_LOOK_M);
        if !guard.check_sweep(obs, sweep).is_free() {
            return None;
        }
        self.note(at.odom, at.now);
        Some(Desire {
            v: -b,
            w,
            behaviour: Behaviour::BackOff,
            reason: format!(
                "{}; {why}: backing along its own track ({backed:.2} of {max:.2} m this episode)",
                d.reason
            ),
        })
    }

    /// Why backing away is not possible, for a boxed-in stop.
    pub fn why_not(&self, at: Situation) -> &'static str {
        if !(at.rear_seen)() && !at.odom.retraces(BACKOFF_LOOK_M) {
            "region behind not seen lately"
        } else if self.backed_so_far() >= at.max_m {
            "backed away as far as allowed"
        } else {
            "behind blocked too"
        }
    }
}
