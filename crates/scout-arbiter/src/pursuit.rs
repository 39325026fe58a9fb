//! Plan following (`nav.mode = "planner"`): while the local planner's plan is fresh and has a
//! carrot, the robot steers at the carrot instead of at the raw goal direction.
//!
//! The plan already goes round what the map knows (cups, dead ends, walls with a gap at one
//! side), so the reactive layers that would otherwise find the way, avoidance and the
//! escape, stand aside; the footprint safety layer still checks every motion after this one.
//! Without a fresh plan, or with a plan that found no path, the reactive stack decides.

use crate::desire::{Desire, clamp_abs, turn_name};
use crate::geometry::Pose;
use crate::params::Params;
use scout_types::plan::{CarrotView, OdomPose, Plan, PlanState};
use scout_types::{Avoidance, Behaviour, Stamp, Turn};

/// The speed never drops below this fraction of `speed.v_max_mps` for a blocked street: the
/// seed's street also counts points beside the path, and the safety layer slows the motion
/// on its arc as far as the footprint needs.
const MIN_SPEED: f64 = 0.3;
/// Beyond this carrot direction the robot turns in place toward it, rad.
const TURN_IN_PLACE_RAD: f64 = 1.2;
/// A turn in place, once begun, goes on the same way until the carrot is within this, rad.
/// Two ways round an obstacle often cost about the same; as the robot turns, the map it sees
/// tips the plan from one to the other, and a turn that followed each flip would swing
/// between them for ever.
const TURN_DONE_RAD: f64 = 0.5;

/// Where the carrot lies from the robot now.
pub type Carrot = CarrotView;

/// The carrot of `plan` seen from `pose`, if the plan was made on a scan at most
/// `stale_scan_s` old and has a path.
pub fn carrot(plan: Option<&Plan>, pose: Pose, params: &Params, now: Stamp) -> Option<Carrot> {
    let pose = OdomPose {
        x: pose.x,
        y: pose.y,
        theta: pose.theta,
    };
    plan?.carrot_from(pose, now, params.stale_scan_s)
}

/// Why there is no carrot to follow, for the reason of the reactive layers' decision.
pub fn why_no_carrot(
    plan: Option<&Plan>,
    handed_back: bool,
    params: &Params,
    now: Stamp,
) -> String {
    if handed_back {
        return "the plan led nowhere for a while: the reactive layers decide".into();
    }
    let Some(plan) = plan else {
        return "no plan yet".into();
    };
    let age = now.saturating_duration_since(plan.stamp).as_secs_f64();
    match &plan.state {
        PlanState::NoPath { reason } => format!("no path: {reason}"),
        PlanState::NoGoal => "plan: no goal".into(),
        PlanState::Ok if age > params.stale_scan_s => format!("plan {age:.2} s old"),
        PlanState::Ok => "plan without a carrot".into(),
    }
}

/// Following the plan without getting this far from where the robot was...
const STUCK_M: f64 = 0.5;
/// ...for this long means the plan leads nowhere (it swings between two ways), s.
const STUCK_S: f64 = 8.0;
/// Then the reactive layers (with the escape) decide for this long, s.
const HAND_BACK_S: f64 = 20.0;

/// The plan follower's state: the way a turn in place goes, and whether following the plan
/// gets the robot anywhere.
#[derive(Debug, Clone, Default)]
pub struct Pursuit {
    turning: Option<Turn>,
    /// Where and when the robot last got [`STUCK_M`] away from the previous such place.
    anchor: Option<(Pose, Stamp)>,
    /// Until when the plan is not followed, after it led nowhere.
    handed_back_until: Option<Stamp>,
}

impl Pursuit {
    /// Whether the plan may be followed now. A plan that kept the robot within [`STUCK_M`]
    /// for [`STUCK_S`] (two ways round an obstacle whose costs swap as the robot looks from
    /// one to the other, or a way the safety layer will not let it take) hands the robot to
    /// the reactive layers for [`HAND_BACK_S`]: their escape follows walls instead of
    /// costs.
    pub fn may_follow(&mut self, pose: Pose, now: Stamp) -> bool {
        if let Some(until) = self.handed_back_until {
            if now < until {
                return false;
            }
            self.handed_back_until = None;
            self.anchor = None;
        }
        match self.anchor {
            Some((at, since)) if (pose.x - at.x).hypot(pose.y - at.y) < STUCK_M => {
                if now.saturating_duration_since(since).as_secs_f64() > STUCK_S {
                    self.handed_back_until =
                        Some(now + std::time::Duration::from_secs_f64(HAND_BACK_S));
                    self.anchor = None;
                    self.turning = None;
                    return false;
                }
            }
            _ => self.anchor = Some((pose, now)),
        }
        true
    }

    /// Another layer decided: a turn in place begins anew next time, and the stuck clock
    /// starts again.
    pub fn idle(&mut self) {
        self.turning = None;
        self.anchor = None;
    }

    /// Whether the plan was handed back to the reactive layers for now.
    pub fn handed_back(&self) -> bool {
        self.handed_back_until.is_some()
    }

    /// Steers at `carrot`: ω = `goal_turn_gain`·(carrot direction), at the street speed (at
    /// least [`MIN_SPEED`] of v_max) scaled by how far ahead the carrot lies; a carrot far
    /// to the side is turned to in place, the way the turn began.
    pub fn follow(
        &mut self,
        av: &Avoidance,
        carrot: Carrot,
        goal_m: Option<f64>,
        params: &Params,
    ) -> Desire {
        let rel = carrot.relative;
        let goal = goal_m.map_or(String::new(), |d| format!(", goal {d:.1} m"));
        let reason = format!(
            "plan: carrot {:.0}° at {:.2} m{goal}",
            rel.to_degrees(),
            carrot.distance
        );
        if rel.abs() < TURN_DONE_RAD {
            self.turning = None;
        }
        if rel.abs() > TURN_IN_PLACE_RAD || self.turning.is_some() {
            let side =
                *self
                    .turning
                    .get_or_insert(if rel >= 0.0 { Turn::Left } else { Turn::Right });
            return Desire {
                v: 0.0,
                w: side.sign() * params.turn_rate,
                behaviour: Behaviour::FollowingPlan,
                reason: format!("{reason}: turning {} to it", turn_name(side)),
            };
        }
        let street = if av.speed.0.is_finite() {
            av.speed.0.max(0.0)
        } else {
            0.0
        };
        Desire {
            v: street.max(MIN_SPEED * params.v_max) * rel.cos().max(0.0),
            w: clamp_abs(params.goal_turn_gain * rel, params.max_turn),
            behaviour: Behaviour::FollowingPlan,
            reason,
        }
    }
}
