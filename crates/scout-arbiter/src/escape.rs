//! Pocket escape: when the goal has come no closer for `safety.no_progress_s`, the robot
//! follows the boundary of what is in the way (Bug2-like) until the goal direction is free
//! and it is closer than where the escape began.
//!
//! An escape runs while it keeps reaching new ground ([`visited`]): following a long
//! boundary out of a deep pocket goes on, circling the same ground fails after
//! `safety.escape_timeout_s`, and the other side is tried. After `safety.max_escapes`
//! failures for a waypoint the robot stops and says so.

mod visited;

use crate::desire::{Desire, GoalView, Turns, clamp_abs, flip, turn_name};
use crate::geometry::{Footprint, Pose, corridor_clearance};
use crate::guard::Obstacles;
use crate::params::Params;
use scout_types::angle::wrap_pi;
use scout_types::{Behaviour, Stamp, Turn};
use visited::Visited;

/// Look-ahead of the boundary follower's free-direction test, m (beyond the front).
const FOLLOW_LOOK_M: f64 = 0.8;
/// Look-ahead of the "goal direction free" leave test, m (at most the goal distance).
const LEAVE_LOOK_M: f64 = 1.5;
/// An escape is left only this much closer to the goal than where it began, m.
const LEAVE_GAIN_M: f64 = 0.2;
/// Escape forward speed, as a fraction of `speed.v_max_mps`.
const ESCAPE_SPEED: f64 = 0.6;
/// Beyond this heading error the boundary follower turns in place, rad.
const FOLLOW_TURN_RAD: f64 = 0.6;
/// However much new ground it reaches, one escape fails after this many `escape_timeout_s`
/// (so that a goal that never comes closer still ends in "escapes failed").
const ESCAPE_CAP_TIMEOUTS: f64 = 4.0;
/// An escape's goal side, when the goal is behind, changes only when the goal is more than
/// this far from straight behind on the other side.
const BEHIND_HYSTERESIS_RAD: f64 = 30.0 * std::f64::consts::PI / 180.0;

/// An escape from a pocket in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EscapeState {
    /// The committed side: `Left` turns left around the obstacle, keeping it on the right.
    pub side: Turn,
    pub started: Stamp,
    /// When this escape last reached ground the robot had not been on (for this waypoint):
    /// `escape_timeout_s` runs from here.
    pub last_new_ground: Stamp,
    /// Goal distance where the escape began (the Bug2 leave condition must beat it).
    pub enter_distance: f64,
}

/// The best goal distance for a waypoint, and when it was reached.
#[derive(Debug, Clone, Copy)]
struct Progress {
    waypoint: usize,
    best: f64,
    best_at: Stamp,
}

/// What the escape looks at in one step.
#[derive(Debug, Clone, Copy)]
pub struct Surroundings<'a, 'b> {
    pub obstacles: &'a Obstacles<'b>,
    pub footprint: Footprint,
    /// The guard's corridor half-width for a direction to count as free, m.
    pub corridor_half_width: f64,
    pub pose: Pose,
    /// The avoidance layer's street speed, m/s.
    pub street: f64,
    pub params: &'a Params,
}

/// The escape layer's state for the current waypoint.
#[derive(Debug, Clone, Default)]
pub struct EscapeLayer {
    progress: Option<Progress>,
    escape: Option<EscapeState>,
    failed: u32,
    gave_up: bool,
    visited: Visited,
    /// While an escape has the goal behind (beyond ±90°): the side it lay on when it went
    /// there, so the boundary sweep keeps starting on that side (see `follow_boundary`).
    goal_behind_side: Option<f64>,
}

impl EscapeLayer {
    pub fn escape(&self) -> Option<EscapeState> {
        self.escape
    }

    /// Escapes that failed for the current waypoint.
    pub fn failed_escapes(&self) -> u32 {
        self.failed
    }

    /// A higher layer holds the robot: the no-progress clock does not run.
    pub fn pause(&mut self, now: Stamp) {
        if let Some(p) = self.progress.as_mut() {
            p.best_at = now;
        }
    }

    /// The layer is off this step: no escape runs.
    pub fn cancel(&mut self) {
        self.escape = None;
    }

    /// Everything forgotten (the stack's mode changed).
    pub fn reset(&mut self) {
        self.escape = None;
        self.progress = None;
        self.visited.clear();
        self.failed = 0;
        self.gave_up = false;
    }

    /// The escape's decision, when it has one: the robot is in an escape, starts one, or
    /// has given up.
    pub fn step(
        &mut self,
        goal: GoalView,
        around: Surroundings,
        turns: &mut Turns,
        now: Stamp,
    ) -> Option<Desire> {
        let params = around.params;
        let d = goal.distance?;
        let progress = match self.progress {
            Some(p) if p.waypoint == goal.waypoint => p,
            _ => {
                self.escape = None;
                self.failed = 0;
                self.gave_up = false;
                self.visited.clear();
                Progress {
                    waypoint: goal.waypoint,
                    best: d,
                    best_at: now,
                }
            }
        };
        let mut progress = progress;
        if d < progress.best - params.progress_m {
            progress.best = d;
            progress.best_at = now;
        }
        self.progress = Some(progress);
        if self.gave_up {
            return Some(Desire::stop(
                Behaviour::Escape,
                format!(
                    "stopped: {} escapes failed, no way toward the goal found",
                    self.failed
                ),
            ));
        }
        let new_ground = self.visited.visit(around.pose.x, around.pose.y, now);
        if let Some(mut esc) = self.escape {
            if new_ground {
                esc.last_new_ground = now;
                self.escape = Some(esc);
            }
            let look = LEAVE_LOOK_M.min(d);
            let hw = around.corridor_half_width;
            let goal_free =
                corridor_clearance(around.obstacles.points, goal.relative, hw, look) >= look;
            if goal_free && d < esc.enter_distance - LEAVE_GAIN_M {
                self.escape = None;
                if let Some(p) = self.progress.as_mut() {
                    p.best = d;
                    p.best_at = now;
                }
                return None;
            }
            let timeout = params.escape_timeout_s;
            if now
                .saturating_duration_since(esc.last_new_ground)
                .as_secs_f64()
                > timeout
                || now.saturating_duration_since(esc.started).as_secs_f64()
                    > ESCAPE_CAP_TIMEOUTS * timeout
            {
                self.failed += 1;
                if self.failed >= params.max_escapes {
                    self.gave_up = true;
                    self.escape = None;
                    return Some(Desire::stop(
                        Behaviour::Escape,
                        format!("stopped: {} escapes failed", self.failed),
                    ));
                }
                esc = EscapeState {
                    side: flip(esc.side),
                    started: now,
                    last_new_ground: now,
                    enter_distance: esc.enter_distance.min(d),
                };
                self.goal_behind_side = None;
                self.escape = Some(esc);
            }
            return Some(self.follow_boundary(esc, goal, d, around, turns));
        }
        let stuck_for = now
            .saturating_duration_since(progress.best_at)
            .as_secs_f64();
        if stuck_for > params.no_progress_s {
            if self.failed >= params.max_escapes {
                self.gave_up = true;
                return Some(Desire::stop(
                    Behaviour::Escape,
                    format!(
                        "stopped: no progress for {stuck_for:.0} s and {} escapes failed",
                        self.failed
                    ),
                ));
            }
            let side = choose_side(around, goal.relative);
            let esc = EscapeState {
                side,
                started: now,
                last_new_ground: now,
                enter_distance: d,
            };
            self.goal_behind_side = None;
            self.escape = Some(esc);
            return Some(self.follow_boundary(esc, goal, d, around, turns));
        }
        None
    }

    fn follow_boundary(
        &mut self,
        esc: EscapeState,
        goal: GoalView,
        d: f64,
        around: Surroundings,
        turns: &mut Turns,
    ) -> Desire {
        let params = around.params;
        turns.committed = Some(esc.side);
        let header = format!(
            "escaping (keeping {} of the obstacle, {} failed), entered at {:.1} m, now {d:.1} m, goal {:.0}°",
            turn_name(esc.side),
            self.failed,
            esc.enter_distance,
            goal.relative.to_degrees()
        );
        // With the goal behind, the sweep starts at ±90° on the goal's side. Near ±180° that
        // side flips with every few degrees of heading (or GPS noise), and each flip turned
        // the robot from the wall it followed back into the pocket it was leaving; so the
        // side is kept from when the goal went behind until it comes in front again.
        let quarter = std::f64::consts::FRAC_PI_2;
        let sweep_from = if goal.relative.is_finite() && goal.relative.abs() > quarter {
            let now_side = goal.relative.signum();
            let side = match self.goal_behind_side {
                // Crossing over behind (within ±BEHIND_HYSTERESIS of 180°) keeps the side.
                Some(s)
                    if s != now_side
                        && goal.relative.abs() > std::f64::consts::PI - BEHIND_HYSTERESIS_RAD =>
                {
                    s
                }
                _ => now_side,
            };
            self.goal_behind_side = Some(side);
            side * quarter
        } else {
            self.goal_behind_side = None;
            goal.relative
        };
        match first_free_direction(around, esc.side, sweep_from) {
            Some(phi) if phi.abs() > FOLLOW_TURN_RAD => Desire {
                v: 0.0,
                w: phi.signum() * params.turn_rate,
                behaviour: Behaviour::Escape,
                reason: format!("{header}: turning to free {:.0}°", phi.to_degrees()),
            },
            Some(phi) => {
                let v_max = params.v_max * ESCAPE_SPEED;
                let street = around.street;
                let v = v_max.min(street.max(0.5 * v_max)) * phi.cos();
                Desire {
                    v,
                    w: clamp_abs(params.goal_turn_gain * phi, params.max_turn),
                    behaviour: Behaviour::Escape,
                    reason: format!("{header}: following free {:.0}°", phi.to_degrees()),
                }
            }
            None => Desire {
                v: 0.0,
                w: esc.side.sign() * params.turn_rate,
                behaviour: Behaviour::Escape,
                reason: format!("{header}: no free direction, turning"),
            },
        }
    }
}

/// The first free direction, sweeping from the goal direction (clamped to the side of the
/// followed obstacle, ±90°) toward the committed side: `Left` sweeps counter-clockwise and
/// so keeps the obstacle on the right. Next to a wall this hugs the wall; where nothing is in
/// the way it heads for the goal, so an escape in open ground does not circle.
fn first_free_direction(around: Surroundings, side: Turn, goal_rel: f64) -> Option<f64> {
    let hw = around.corridor_half_width;
    let fp = around.footprint;
    let look = FOLLOW_LOOK_M + (fp.center_x + fp.half_length).max(0.0);
    let quarter = std::f64::consts::FRAC_PI_2;
    let start = if goal_rel.is_finite() {
        goal_rel.clamp(-quarter, quarter)
    } else {
        -side.sign() * quarter
    };
    (0..=27).find_map(|k| {
        let phi = wrap_pi(start + side.sign() * (10.0 * k as f64).to_radians());
        (corridor_clearance(around.obstacles.points, phi, hw, look) >= look).then_some(phi)
    })
}

/// The side whose first free direction lies closer to the goal.
fn choose_side(around: Surroundings, goal_rel: f64) -> Turn {
    let cost = |side| {
        first_free_direction(around, side, goal_rel)
            .map_or(f64::INFINITY, |phi| wrap_pi(phi - goal_rel).abs())
    };
    if cost(Turn::Right) < cost(Turn::Left) {
        Turn::Right
    } else {
        Turn::Left
    }
}
