//! Plan following (`nav.mode = "planner"`): while the local planner's plan is fresh and has a
//! carrot, the robot steers at the carrot instead of at the raw goal direction.
//!
//! The plan already goes round what the map knows (cups, dead ends, walls with a gap at one
//! side), so the reactive layers that would otherwise find the way, avoidance and the
//! escape, stand aside; the footprint safety layer still checks every motion after this one.
//! Without a fresh plan, or with a plan that found no path, the reactive stack decides.

use crate::desire::{Desire, clamp_abs};
use crate::geometry::Pose;
use crate::params::Params;
use scout_types::angle::wrap_pi;
use scout_types::plan::Plan;
use scout_types::{Avoidance, Behaviour, Stamp};

/// The speed never drops below this fraction of `speed.v_max_mps` for a blocked street: the
/// seed's street also counts points beside the path, and the safety layer slows the motion
/// on its arc as far as the footprint needs.
const MIN_SPEED: f64 = 0.3;
/// Beyond this carrot direction the robot turns in place toward it, rad.
const TURN_IN_PLACE_RAD: f64 = 1.2;

/// Where the carrot lies from the robot now.
#[derive(Debug, Clone, Copy)]
pub struct Carrot {
    /// Direction in the robot frame, rad.
    pub relative: f64,
    /// m.
    pub distance: f64,
}

/// The carrot of `plan` seen from `pose`, if the plan was made on a scan at most
/// `stale_scan_s` old and has a path.
pub fn carrot(plan: Option<&Plan>, pose: Pose, params: &Params, now: Stamp) -> Option<Carrot> {
    let plan = plan.filter(|p| p.is_ok())?;
    let age = now.saturating_duration_since(plan.stamp).as_secs_f64();
    if age > params.stale_scan_s {
        return None;
    }
    let [cx, cy] = plan.carrot?;
    let (dx, dy) = (cx - pose.x, cy - pose.y);
    let distance = dx.hypot(dy);
    if !distance.is_finite() {
        return None;
    }
    Some(Carrot {
        relative: wrap_pi(dy.atan2(dx) - pose.theta),
        distance,
    })
}

/// Steers at `carrot`: ω = `goal_turn_gain`·(carrot direction), at the street speed (at
/// least [`MIN_SPEED`] of v_max) scaled by how far ahead the carrot lies.
pub fn follow(av: &Avoidance, carrot: Carrot, goal_m: Option<f64>, params: &Params) -> Desire {
    let rel = carrot.relative;
    let street = if av.speed.0.is_finite() {
        av.speed.0.max(0.0)
    } else {
        0.0
    };
    let v = if rel.abs() > TURN_IN_PLACE_RAD {
        0.0
    } else {
        street.max(MIN_SPEED * params.v_max) * rel.cos().max(0.0)
    };
    let w = clamp_abs(params.goal_turn_gain * rel, params.max_turn);
    let goal = goal_m.map_or(String::new(), |d| format!(", goal {d:.1} m"));
    Desire {
        v,
        w,
        behaviour: Behaviour::FollowingPlan,
        reason: format!(
            "plan: carrot {:.0}° at {:.2} m{goal}",
            rel.to_degrees(),
            carrot.distance
        ),
    }
}
