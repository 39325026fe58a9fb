//! The vocabulary the layers share: what a behaviour wants ([`Desire`]), the goal as they see
//! it ([`GoalView`]), the turn the arbiter has committed to ([`Turns`]), and small helpers.

use crate::geometry::Point;
use scout_types::{Behaviour, Stamp, Turn};

/// Below this the robot counts as not driving, m/s.
pub const V_EPS: f64 = 1e-3;
/// Below this the robot counts as not turning, rad/s.
pub const W_EPS: f64 = 1e-3;
/// A speed limit below this is no motion worth making: the path counts as blocked, m/s.
pub const V_MIN: f64 = 0.02;

/// What a behaviour wants, before the safety layer and shaping.
#[derive(Debug, Clone)]
pub struct Desire {
    pub v: f64,
    pub w: f64,
    pub behaviour: Behaviour,
    pub reason: String,
}

impl Desire {
    pub fn stop(behaviour: Behaviour, reason: impl Into<String>) -> Self {
        Self {
            v: 0.0,
            w: 0.0,
            behaviour,
            reason: reason.into(),
        }
    }

    pub fn is_stop(&self) -> bool {
        self.v.abs() < V_EPS && self.w.abs() < W_EPS
    }
}

/// The goal as the behaviours see it this step: its direction in the robot frame now (rad),
/// its distance when a fix gives one (m), and which waypoint it is.
#[derive(Debug, Clone, Copy)]
pub struct GoalView {
    pub relative: f64,
    pub distance: Option<f64>,
    pub waypoint: usize,
}

/// The turn decisions that outlive one layer's step. Avoidance, the escape and the safety
/// layer each set the side they turn to; the safety layer prefers it when it must turn in
/// place, and goal seeking does not turn back into a side the safety layer just refused.
#[derive(Debug, Clone, Copy, Default)]
pub struct Turns {
    /// The side a rotation in place was committed to.
    pub committed: Option<Turn>,
    /// The side the safety layer last refused a turn to, and when.
    pub refused: Option<(Turn, Stamp)>,
    /// The side γ points to this step.
    pub gamma_hint: Option<Turn>,
}

/// `x` limited to ±`max`; 0 for a value that is not finite.
pub fn clamp_abs(x: f64, max: f64) -> f64 {
    if !x.is_finite() {
        return 0.0;
    }
    x.clamp(-max, max)
}

pub fn flip(t: Turn) -> Turn {
    match t {
        Turn::Left => Turn::Right,
        Turn::Right => Turn::Left,
    }
}

pub fn turn_name(t: Turn) -> &'static str {
    match t {
        Turn::Left => "left",
        Turn::Right => "right",
    }
}

/// An obstacle point for a decision's reason.
pub fn describe(p: Option<Point>) -> String {
    match p {
        Some(p) => format!(
            "a hit at {:.2} m, {:.0}°",
            p.x.hypot(p.y),
            p.y.atan2(p.x).to_degrees()
        ),
        None => "an obstacle".into(),
    }
}
