//! Collision avoidance over goal seeking: the seed's subsumption, with the handover
//! hysteresis between the two and the committed turn of a rotation in place (full mode).
//!
//! Avoidance is entered above `safety.enter_avoid_deg` of γ (or when the street is
//! blocked) and left for goal seeking only below `safety.leave_avoid_deg`, with the street
//! free, after `safety.min_dwell_s`: γ hovering around one threshold no longer makes the
//! robot zig-zag between the two.

use crate::desire::{Desire, GoalView, Turns, V_MIN, W_EPS, clamp_abs, turn_name};
use crate::guard::{Guard, Obstacles, THROUGH_LOOK_M};
use crate::params::Params;
use scout_types::{Avoidance, Behaviour, Stamp, Turn};
use std::fmt::Write as _;

/// A blocked street is driven through (see [`THROUGH_LOOK_M`]) at this fraction of
/// `speed.v_max_mps`.
const THROUGH_SPEED: f64 = 0.4;
/// Goal seeking does not turn back into a side the safety layer refused for at least this
/// long (or `safety.min_dwell_s` when that is longer), s.
const REFUSED_HOLD_MIN_S: f64 = 0.5;

/// Avoidance or goal seeking, for the handover hysteresis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handover {
    GoalSeeking,
    Avoiding,
}

/// The handover state and when it was entered.
#[derive(Debug, Clone)]
pub struct HandoverLayer {
    state: Handover,
    since: Option<Stamp>,
}

impl Default for HandoverLayer {
    fn default() -> Self {
        Self {
            state: Handover::GoalSeeking,
            since: None,
        }
    }
}

impl HandoverLayer {
    pub fn state(&self) -> Handover {
        self.state
    }

    /// Back to goal seeking (the stack's mode changed).
    pub fn reset(&mut self) {
        self.state = Handover::GoalSeeking;
    }

    /// Avoidance or goal seeking toward `goal`. `through` is the guard and the obstacles
    /// when the footprint check is on: a blocked street the footprint has a clear way
    /// through is then driven through slowly instead of turning on the spot.
    pub fn decide(
        &mut self,
        av: &Avoidance,
        goal: GoalView,
        turns: &mut Turns,
        through: Option<(&mut Guard, &Obstacles)>,
        params: &Params,
        now: Stamp,
    ) -> Desire {
        let full = params.full();
        let gamma = av.gamma.0;
        let (turn_rate, max_turn) = (params.turn_rate, params.max_turn);
        let street = street_speed(av);
        let hysteresis = full && params.hysteresis;
        let avoiding = if hysteresis {
            self.update(av, turns, params, now)
        } else {
            turns.committed = None;
            av.rotate.is_some() || gamma.abs().to_degrees() >= params.goal_gamma_threshold_deg
        };
        if let Some(t) = av.rotate {
            // The seed's street is a rectangle from the laser that also counts points beside
            // the robot; when the footprint itself has a clear way along γ, go through slowly
            // instead of turning on the spot (turning is what goes wrong next to posts).
            if let Some((guard, obstacles)) = through {
                let w = clamp_abs(params.avoid_turn_gain * gamma, max_turn);
                let v = params.v_max * THROUGH_SPEED;
                if v > V_MIN && guard.way_through(obstacles, v, w) {
                    return Desire {
                        v,
                        w,
                        behaviour: Behaviour::Avoidance,
                        reason: format!(
                            "street blocked, but the footprint has {THROUGH_LOOK_M} m clear along γ = {:.1}°: going through",
                            gamma.to_degrees()
                        ),
                    };
                }
            }
            let t = if hysteresis {
                *turns.committed.get_or_insert(t)
            } else {
                t
            };
            let dto = av
                .dto
                .map(|d| format!("{:.2} m", d.0))
                .unwrap_or_else(|| "?".into());
            return Desire {
                v: 0.0,
                w: t.sign() * turn_rate,
                behaviour: Behaviour::Avoidance,
                reason: format!("street blocked at {dto}: rotating {}", turn_name(t)),
            };
        }
        if avoiding {
            return Desire {
                v: street,
                w: clamp_abs(params.avoid_turn_gain * gamma, max_turn),
                behaviour: Behaviour::Avoidance,
                reason: format!(
                    "avoiding: γ = {:.1}°, street speed {street:.2} m/s",
                    gamma.to_degrees()
                ),
            };
        }
        seek(gamma, street, goal, turns, params, now)
    }

    /// Enter avoidance above `enter_avoid_deg` (or when the street is blocked); return to
    /// goal seeking only below `leave_avoid_deg`, with the street free, after `min_dwell_s`.
    fn update(&mut self, av: &Avoidance, turns: &mut Turns, params: &Params, now: Stamp) -> bool {
        let g = av.gamma.0.abs().to_degrees();
        match self.state {
            Handover::GoalSeeking => {
                if av.rotate.is_some() || g > params.enter_avoid_deg {
                    self.state = Handover::Avoiding;
                    self.since = Some(now);
                }
            }
            Handover::Avoiding => {
                let dwelt = self
                    .since
                    .map(|t| now.saturating_duration_since(t).as_secs_f64())
                    .unwrap_or(f64::INFINITY);
                if av.rotate.is_none() && g < params.leave_avoid_deg && dwelt >= params.min_dwell_s
                {
                    self.state = Handover::GoalSeeking;
                    self.since = Some(now);
                    turns.committed = None;
                }
            }
        }
        self.state == Handover::Avoiding
    }
}

/// The avoidance layer's street speed, m/s (0 when it is not a number).
pub fn street_speed(av: &Avoidance) -> f64 {
    let v = av.speed.0;
    if v.is_finite() { v.max(0.0) } else { 0.0 }
}

/// Goal seeking: ω = `goal_turn_gain`·(goal direction) at the street speed. In full mode a
/// goal far to the side is turned to mostly in place, and the robot does not turn back into
/// a side the safety layer just refused.
fn seek(
    gamma: f64,
    street: f64,
    goal: GoalView,
    turns: &Turns,
    params: &Params,
    now: Stamp,
) -> Desire {
    let rel = goal.relative;
    let max_turn = params.max_turn;
    let mut w = clamp_abs(params.goal_turn_gain * rel, max_turn);
    let mut v = street;
    let mut reason = String::with_capacity(64);
    let _ = write!(reason, "goal {:.1}°", rel.to_degrees());
    if let Some(d) = goal.distance {
        let _ = write!(reason, " at {d:.1} m");
    }
    if params.full() {
        v *= rel.cos().max(0.0);
        let hold = params.min_dwell_s.max(REFUSED_HOLD_MIN_S);
        if let Some((side, at)) = turns.refused
            && now.saturating_duration_since(at).as_secs_f64() < hold
            && w.abs() > W_EPS
            && w.signum() == side.sign()
        {
            w = clamp_abs(params.avoid_turn_gain * gamma, max_turn);
            if w.signum() == side.sign() {
                w = 0.0;
            }
            v = street;
            let _ = write!(
                reason,
                "; not turning {}: just refused there",
                turn_name(side)
            );
        }
    }
    Desire {
        v,
        w,
        behaviour: Behaviour::GoalSeeking,
        reason,
    }
}

/// The side γ points to.
pub fn gamma_side(av: &Avoidance) -> Option<Turn> {
    if av.gamma.0 > 0.0 {
        Some(Turn::Left)
    } else if av.gamma.0 < 0.0 {
        Some(Turn::Right)
    } else {
        None
    }
}
