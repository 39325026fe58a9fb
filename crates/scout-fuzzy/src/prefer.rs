//! Which way the navigator prefers: straight ahead, as in the seed, or, while the local
//! planner has a fresh plan, the direction of its carrot.
//!
//! The carrot is seen from the pose the arbiter dead-reckoned at its last decision, one
//! scan period before the scan this direction is for: at the turn rates the robot has, the
//! direction is off by a few degrees at most, and μA is a broad parabola.

use scout_types::DeadReckoning;
use scout_types::Stamp;
use scout_types::config::NavMode;
use scout_types::plan::Plan;

/// The preferred direction, rad in the robot frame, for the scan of `now`: the carrot's
/// direction when `mode` plans and `plan` was made on a scan at most `max_age_s` old, else 0.
pub fn preferred_direction(
    mode: NavMode,
    plan: Option<&Plan>,
    odometry: Option<&DeadReckoning>,
    now: Stamp,
    max_age_s: f64,
) -> f64 {
    if mode != NavMode::Planner {
        return 0.0;
    }
    match (plan, odometry) {
        (Some(plan), Some(odometry)) => plan
            .carrot_from(odometry.pose, now, max_age_s)
            .map_or(0.0, |c| c.relative),
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scout_types::plan::{OdomPose, PlanState};
    use std::time::Duration;

    fn plan(stamp: Stamp, carrot: [f64; 2]) -> Plan {
        Plan {
            stamp,
            state: PlanState::Ok,
            path: vec![[0.0, 0.0], carrot],
            carrot: Some(carrot),
            cost: 1.0,
        }
    }

    fn odometry(theta: f64) -> DeadReckoning {
        DeadReckoning {
            stamp: Stamp::now(),
            pose: OdomPose {
                x: 0.0,
                y: 0.0,
                theta,
            },
            at_scan: None,
            goal: None,
            stall: None,
            line: None,
        }
    }

    #[test]
    fn the_carrot_of_a_fresh_plan_in_planner_mode_else_straight_ahead() {
        let t0 = Stamp::now();
        let later = t0 + Duration::from_millis(100);
        let p = plan(t0, [1.0, 1.0]);
        let o = odometry(0.0);
        let dir = preferred_direction(NavMode::Planner, Some(&p), Some(&o), later, 0.2);
        assert!((dir - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        // Seen from a robot turned left by 45°, the carrot is straight ahead.
        let turned = odometry(std::f64::consts::FRAC_PI_4);
        let dir = preferred_direction(NavMode::Planner, Some(&p), Some(&turned), later, 0.2);
        assert!(dir.abs() < 1e-12);
        assert_eq!(
            preferred_direction(NavMode::Reactive, Some(&p), Some(&o), later, 0.2),
            0.0
        );
        assert_eq!(
            preferred_direction(NavMode::Planner, Some(&p), Some(&o), later, 0.05),
            0.0
        );
        assert_eq!(
            preferred_direction(NavMode::Planner, None, Some(&o), later, 0.2),
            0.0
        );
        assert_eq!(
            preferred_direction(NavMode::Planner, Some(&p), None, later, 0.2),
            0.0
        );
        let none = Plan::without_path(t0, PlanState::NoPath { reason: "x".into() });
        assert_eq!(
            preferred_direction(NavMode::Planner, Some(&none), Some(&o), later, 0.2),
            0.0
        );
    }
}
