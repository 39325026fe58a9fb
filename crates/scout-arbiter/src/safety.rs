//! The footprint safety layer: every motion a lower layer wants passes through it.
//!
//! It lets the motion through, slows it on the same arc, turns in place (preferring the
//! side the motion turned to, then the other), backs away ([`backoff`]), creeps forward to
//! make room, turns as far as it safely goes, or stops boxed in, in that order. A side
//! counts as free for a rotation only with room for a real turn, so that a post inside the
//! corner circle (where neither side can turn far) makes the robot back away instead of
//! swinging between the two limits.

mod backoff;

pub use backoff::Situation;

use crate::desire::{Desire, Turns, V_EPS, V_MIN, W_EPS, describe, flip, turn_name};
use crate::guard::{Guard, Obstacles};
use backoff::{BACKOFF_LOOK_M, BACKOFF_TURN, Backoff};
use scout_types::{Behaviour, Turn};

/// Backed less than this in the episode counts as not backed yet, m.
const NOT_BACKED_M: f64 = 1e-3;

/// The safety layer's own state: the back-off episode.
#[derive(Debug, Clone, Default)]
pub struct SafetyLayer {
    backoff: Backoff,
}

/// What the layer decides with, besides the desire.
pub struct Ground<'a, 'b> {
    pub guard: &'a mut Guard,
    pub obstacles: &'a Obstacles<'b>,
    pub turns: &'a mut Turns,
    pub at: Situation<'a>,
    /// Rotation in place, rad/s.
    pub turn_rate: f64,
}

impl SafetyLayer {
    /// A stop or a layer without the footprint check decided: the back-off episode ends.
    pub fn end_backoff(&mut self) {
        self.backoff.end();
    }

    /// Books the last command against the back-off episode (see [`Backoff::account`]).
    pub fn account(&mut self, at: Situation) {
        self.backoff.account(at.odom, at.max_m, at.now);
    }

    /// Lets `d` through, limits it, turns the other way, backs away, or stops boxed in.
    /// Returns the new desire and whether it changed.
    pub fn apply(&mut self, d: Desire, g: &mut Ground) -> (Desire, bool) {
        if d.v.abs() < V_EPS {
            let dir = if d.w > 0.0 { Turn::Left } else { Turn::Right };
            let rate = d.w.abs();
            return self.rotation(&d, dir, rate, g, "");
        }
        let r = g.guard.check(g.obstacles, d.v, d.w);
        if r.is_free() {
            return (d, false);
        }
        if let Some((v, w)) = g.guard.limit_motion(g.obstacles, d.v, d.w) {
            let reason = format!(
                "{}; limited to {v:.2} m/s by {}",
                d.reason,
                describe(r.blocker)
            );
            return (
                Desire {
                    v,
                    w,
                    behaviour: Behaviour::Safety,
                    reason,
                },
                true,
            );
        }
        // The path is blocked: turn in place, preferring the side the command turned to.
        let preferred = if d.w > W_EPS {
            Turn::Left
        } else if d.w < -W_EPS {
            Turn::Right
        } else {
            g.turns
                .committed
                .or(g.turns.gamma_hint)
                .unwrap_or(Turn::Left)
        };
        let context = format!("path blocked by {}; ", describe(r.blocker));
        let rate = g.turn_rate;
        let (out, _) = self.rotation(&d, preferred, rate, g, &context);
        (out, true)
    }

    /// A rotation in place toward `dir`, as the layer allows it.
    fn rotation(
        &mut self,
        d: &Desire,
        dir: Turn,
        rate: f64,
        g: &mut Ground,
        context: &str,
    ) -> (Desire, bool) {
        let unchanged = d.v.abs() < V_EPS && d.w.abs() > W_EPS && d.w.signum() == dir.sign();
        // Something inside the circle the corners sweep: no full turn is possible on this
        // spot, and turning is what goes wrong next to posts. Back out of it first while the
        // way back is known.
        if let Some(p) = g.guard.inside_turning_circle(g.obstacles) {
            let why = format!("{context}{} inside the turning circle", describe(Some(p)));
            if let Some(back) = self
                .backoff
                .try_backoff(g.guard, g.obstacles, g.at, d, &why)
            {
                return (back, true);
            }
        }
        let room = g.guard.room_sweep(dir, rate);
        let r = g.guard.check_sweep(g.obstacles, room);
        let turn = |side: Turn, behaviour, reason: String| Desire {
            v: 0.0,
            w: side.sign() * rate,
            behaviour,
            reason,
        };
        if r.is_free() {
            if unchanged {
                return (d.clone(), false);
            }
            g.turns.committed = Some(dir);
            let reason = format!("{}; {context}turning {} in place", d.reason, turn_name(dir));
            return (turn(dir, Behaviour::Safety, reason), true);
        }
        g.turns.refused = Some((dir, g.at.now));
        let other = flip(dir);
        let room_other = g.guard.room_sweep(other, rate);
        if g.guard.check_sweep(g.obstacles, room_other).is_free() {
            g.turns.committed = Some(other);
            let reason = format!(
                "{}; {context}turning {} would touch {}: turning {}",
                d.reason,
                turn_name(dir),
                describe(r.blocker),
                turn_name(other)
            );
            return (turn(other, Behaviour::Safety, reason), true);
        }
        let why = format!(
            "{context}no room to turn either way ({})",
            describe(r.blocker)
        );
        if let Some(back) = self
            .backoff
            .try_backoff(g.guard, g.obstacles, g.at, d, &why)
        {
            return (back, true);
        }
        // Nothing behind either: creep forward to make room, where the scanner can see, but
        // only before this episode backed at all: creeping forward into the spot just backed
        // out of is the back-off/creep ping-pong. Then the turn as far as it goes, the
        // boxed-in stop and the escape layer (which switches sides) take over.
        let creep = g.at.speed;
        if creep > V_MIN && self.backoff.backed_so_far() < NOT_BACKED_M {
            for w in [0.0, BACKOFF_TURN * dir.sign(), -BACKOFF_TURN * dir.sign()] {
                let sweep = g.guard.slow_sweep(creep, w, BACKOFF_LOOK_M);
                if g.guard.check_sweep(g.obstacles, sweep).is_free() {
                    let reason = format!("{}; {why}: creeping forward to make room", d.reason);
                    return (
                        Desire {
                            v: creep,
                            w,
                            behaviour: Behaviour::Safety,
                            reason,
                        },
                        true,
                    );
                }
            }
        }
        // Nothing behind either: turn as far as it safely goes.
        for side in [dir, other] {
            if g.guard
                .check(g.obstacles, 0.0, side.sign() * rate)
                .is_free()
            {
                let reason = format!(
                    "{}; {why}: turning {} as far as it goes",
                    d.reason,
                    turn_name(side)
                );
                return (turn(side, Behaviour::Safety, reason), true);
            }
        }
        let behind = self.backoff.why_not(g.at);
        (
            Desire::stop(Behaviour::BoxedIn, format!("boxed in: {why}; {behind}")),
            true,
        )
    }
}
