//! The guard: whether a motion keeps the swept footprint clear of every obstacle point.
//!
//! A leaf every layer may ask. A command (v, ω) is checked over its horizon: held for the
//! reaction time, then braked to a stop on the same curvature. A command that turns the
//! other way than the robot does now is also checked for the arc swept while the old turn
//! unwinds, from the robot's estimated motion (the commands sent, followed at its
//! acceleration limits): a stop is sent at once, but the wheels take a while to get there.

use crate::desire::{V_EPS, V_MIN, W_EPS};
use crate::geometry::{Footprint, Point, Sweep, SweepChecker, SweepResult, speed_to_stop_within};
use crate::params::Params;
use scout_types::Turn;

/// A side counts as free for a rotation in place only with this much room to turn, rad.
const ROOM_TO_TURN_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// A sweep that turns more than this keeps [`BLIND_TURN_EXTRA_M`] more than the margin to
/// the points seen from one side only, rad.
const BLIND_TURN_RAD: f64 = 0.05;
/// How much more, m: about how far such a point may lie from the obstacle's unseen edge.
const BLIND_TURN_EXTRA_M: f64 = 0.03;
/// A blocked street is driven through when the footprint is free along γ for this long, m.
pub const THROUGH_LOOK_M: f64 = 0.6;

/// The obstacle points of a step, robot frame: seen ones first, then from `memory_from` on
/// the remembered points in the blind sector (whose far side was never seen).
#[derive(Debug, Clone, Copy)]
pub struct Obstacles<'a> {
    pub points: &'a [Point],
    pub memory_from: usize,
}

/// The swept-footprint check with the robot's size, limits and estimated motion.
#[derive(Debug, Clone)]
pub struct Guard {
    footprint: Footprint,
    checker: SweepChecker,
    margin: f64,
    blind_margin: f64,
    reaction_s: f64,
    max_decel: f64,
    angular_accel: f64,
    /// How the robot is estimated to move (linear, angular): the commands sent, followed at
    /// the robot's acceleration limits.
    moving: (f64, f64),
    /// The motion a new command starts from: the faster of `moving` and the last command
    /// sent (see [`Guard::check`]).
    previous: (f64, f64),
}

impl Guard {
    pub fn new(footprint: Footprint, params: &Params) -> Self {
        let mut g = Self {
            footprint,
            checker: SweepChecker::new(),
            margin: 0.0,
            blind_margin: 0.0,
            reaction_s: 0.0,
            max_decel: 1.0,
            angular_accel: 1.0,
            moving: (0.0, 0.0),
            previous: (0.0, 0.0),
        };
        g.set_params(footprint, params);
        g
    }

    /// A new configuration; the motion estimate is kept.
    pub fn set_params(&mut self, footprint: Footprint, params: &Params) {
        self.footprint = footprint;
        self.margin = params.margin;
        self.blind_margin = params.blind_margin;
        self.reaction_s = params.reaction_s;
        self.max_decel = params.max_decel;
        self.angular_accel = params.angular_accel;
    }

    pub fn footprint(&self) -> Footprint {
        self.footprint
    }

    /// The time a command stays in force before the next decision can change it, s.
    pub fn reaction_time_s(&self) -> f64 {
        self.reaction_s
    }

    /// Follows the estimated motion toward the command `(v, ω)` in force for `dt` seconds.
    pub fn advance_motion(&mut self, v: f64, w: f64, dt: f64) {
        let (mv, mw) = self.moving;
        self.moving = (
            approach(mv, v, self.max_decel * dt),
            approach(mw, w, self.angular_accel * dt),
        );
    }

    /// A decision begins with `sent` the last command sent: the motion it starts from is the
    /// faster of that and the estimate, where both go the same way.
    pub fn begin_decision(&mut self, sent: (f64, f64)) {
        let (sv, sw) = sent;
        let (mv, mw) = self.moving;
        let faster = |sent: f64, est: f64| {
            if sent * est > 0.0 && sent.abs() > est.abs() {
                sent
            } else {
                est
            }
        };
        self.previous = (faster(sv, mv), faster(sw, mw));
    }

    /// The sweep checked for the command `(v, ω)`: reaction time at that command, then
    /// braking to a stop on the same curvature.
    pub fn horizon(&self, v: f64, w: f64) -> Sweep {
        Sweep::of_command(v, w, self.reaction_s, self.max_decel, self.angular_accel)
    }

    /// Checks `(v, ω)` against `points` (all seen, robot frame) with the margin only.
    pub fn check_motion(&mut self, points: &[Point], v: f64, w: f64) -> SweepResult {
        let sweep = self.horizon(v, w);
        let fp = self.footprint;
        self.checker.check(points, &fp, self.margin, sweep)
    }

    /// Checks one sweep.
    pub fn check_sweep(&mut self, obs: &Obstacles, sweep: Sweep) -> SweepResult {
        let fp = self.footprint;
        let margin = self.margin;
        // Backing goes where the scanner cannot look: remembered points there were seen from
        // one side only, so keep the larger blind margin to them. A turn swings the rear
        // corners through that sector too (forward on a tight arc as much as in place): a
        // post behind beside the robot, seen only on its far side, was touched by the rear
        // corner of an escape turning away from it.
        let blind = if sweep.s < 0.0 {
            margin.max(self.blind_margin)
        } else if sweep.theta.abs() > BLIND_TURN_RAD {
            margin + BLIND_TURN_EXTRA_M
        } else {
            margin
        };
        self.checker
            .check_split(obs.points, obs.memory_from, &fp, margin, blind, sweep)
    }

    /// Checks the command `(v, ω)`: its horizon, and when it turns the other way than the
    /// robot does now, the arc swept while the old turn unwinds.
    pub fn check(&mut self, obs: &Obstacles, v: f64, w: f64) -> SweepResult {
        let sweep = self.horizon(v, w);
        let r = self.check_sweep(obs, sweep);
        if !r.is_free() {
            return r;
        }
        // Turning the other way now: the wheels first brake the old turn, and the robot
        // sweeps that arc before the new one starts (it moves on at about the faster of the
        // two speeds while it does). An in-place check misses the corner that goes forward
        // into a post while the turn unwinds.
        let (v0, w0) = self.previous;
        if w0.is_finite() && w0 * w <= 0.0 && w0.abs() > W_EPS {
            let t_brake = w0.abs() / self.angular_accel;
            let v_on = if v0.is_finite() && v0 * v > 0.0 && v0.abs() > v.abs() {
                v0
            } else {
                v
            };
            let brake = Sweep {
                s: v_on * t_brake,
                theta: w0 * t_brake / 2.0,
            };
            if brake.theta.abs() > 0.02 {
                let b = self.check_sweep(obs, brake);
                if !b.is_free() {
                    return b;
                }
            }
        }
        r
    }

    /// The command itself if it passes, or the same arc slowed down so that it does, or
    /// `None` when even that fails.
    pub fn limit_motion(&mut self, obs: &Obstacles, v: f64, w: f64) -> Option<(f64, f64)> {
        if v.abs() < V_EPS && w.abs() < W_EPS {
            return Some((0.0, 0.0));
        }
        let r = self.check(obs, v, w);
        if r.is_free() {
            return Some((v, w));
        }
        if v.abs() < V_EPS {
            return None;
        }
        let sweep = self.horizon(v, w);
        let mut v2 = speed_to_stop_within(r.free * sweep.s.abs(), self.reaction_s, self.max_decel)
            .min(v.abs());
        for _ in 0..6 {
            if v2 < V_MIN {
                break;
            }
            let (vs, ws) = (v.signum() * v2, w * v2 / v.abs());
            if self.check(obs, vs, ws).is_free() {
                return Some((vs, ws));
            }
            v2 *= 0.7;
        }
        None
    }

    /// Whether the arc of `(v, ω)` is free for the footprint over [`THROUGH_LOOK_M`].
    pub fn way_through(&mut self, obs: &Obstacles, v: f64, w: f64) -> bool {
        let s = THROUGH_LOOK_M;
        let sweep = Sweep {
            s,
            theta: w / v * s,
        };
        self.check_sweep(obs, sweep).is_free()
    }

    /// The sweep a rotation toward `dir` must have free to count as room to turn: at least
    /// [`ROOM_TO_TURN_RAD`], and never less than its own horizon.
    pub fn room_sweep(&self, dir: Turn, rate: f64) -> Sweep {
        let horizon = self.horizon(0.0, dir.sign() * rate.max(W_EPS));
        Sweep {
            s: 0.0,
            theta: dir.sign() * horizon.theta.abs().max(ROOM_TO_TURN_RAD),
        }
    }

    /// The sweep of a slow straight or curved motion at `v` (back-off or creep), looking
    /// `extra_m` beyond its horizon.
    pub fn slow_sweep(&self, v: f64, w: f64, extra_m: f64) -> Sweep {
        let mut sweep = self.horizon(v, w);
        let extra = (sweep.s.abs() + extra_m) / sweep.s.abs().max(1e-6);
        sweep.s *= extra;
        sweep.theta *= extra;
        sweep
    }

    /// The nearest obstacle point inside the circle the footprint's corners sweep when
    /// turning in place (plus the margin), if any.
    pub fn inside_turning_circle(&self, obs: &Obstacles) -> Option<Point> {
        let r = self.footprint.reach() + self.margin;
        let r2 = r * r;
        obs.points
            .iter()
            .filter(|p| p.norm_sq() < r2 && !self.footprint.contains(**p))
            .min_by(|a, b| a.norm_sq().total_cmp(&b.norm_sq()))
            .copied()
    }

    /// The half-width of the corridor a direction must have free to be driven along: the
    /// footprint turned any way, the margin and 3 cm.
    pub fn corridor_half_width(&self) -> f64 {
        self.footprint
            .half_width
            .max(self.footprint.half_length * 0.8)
            + self.margin
            + 0.03
    }
}

/// `from` moved toward `to` by at most `step` (a finite result for any input).
fn approach(from: f64, to: f64, step: f64) -> f64 {
    if !from.is_finite() || !to.is_finite() {
        return if to.is_finite() { to } else { 0.0 };
    }
    from + (to - from).clamp(-step.abs(), step.abs())
}
