//! The goal as the behaviours see it: the GPS navigator's direction, turned by the robot's
//! own rotation since it was computed, or (without a trusted fix) the last direction kept
//! for `arbiter.no_fix_timeout_s` when `arbiter.no_fix = "keep_heading"`.

use crate::desire::{Desire, GoalView};
use crate::memory::Odometry;
use crate::params::Params;
use scout_types::angle::wrap_pi;
use scout_types::config::NoFixPolicy;
use scout_types::{Behaviour, GoalDirection, GoalState, Stamp};

/// The last goal direction seen with a trusted fix.
#[derive(Debug, Clone, Copy)]
struct LastSeek {
    relative: f64,
    theta: f64,
    at: Stamp,
    waypoint: usize,
}

/// Where the robot is to go this step.
#[derive(Debug, Clone)]
pub enum Aim {
    /// Toward the goal.
    Goal(GoalView),
    /// No trusted fix: on along the last goal direction.
    KeepHeading(GoalView),
    /// Nowhere: goal reached, no goal, or no fix to go on.
    Stop(Desire),
}

/// `desire` within the speed limit of the waypoint sought (a mission file's `speed_mps`): a
/// faster forward motion is slowed on the same arc (ω scaled with v), so the path it steers
/// stays the same. Backing off and turning in place are left alone.
pub fn within_speed_limit(desire: Desire, goal: &GoalDirection) -> Desire {
    let GoalState::Seeking { leg, .. } = &goal.state else {
        return desire;
    };
    match leg.speed_limit_mps {
        Some(limit) if limit.is_finite() && limit > 0.0 && desire.v > limit => {
            let k = limit / desire.v;
            Desire {
                v: limit,
                w: desire.w * k,
                reason: format!("{}; waypoint speed limit {limit} m/s", desire.reason),
                ..desire
            }
        }
        _ => desire,
    }
}

/// Remembers the last goal direction for the no-fix policy.
#[derive(Debug, Clone, Default)]
pub struct GoalTracker {
    last_seek: Option<LastSeek>,
}

impl GoalTracker {
    pub fn aim(
        &mut self,
        goal: &GoalDirection,
        odom: &Odometry,
        params: &Params,
        now: Stamp,
    ) -> Aim {
        let theta = odom.pose().theta;
        match &goal.state {
            GoalState::Reached => Aim::Stop(Desire::stop(Behaviour::GoalReached, "goal reached")),
            GoalState::Idle => Aim::Stop(Desire::stop(Behaviour::Idle, "no goal set")),
            GoalState::Paused { waypoint, left_s } => Aim::Stop(Desire::stop(
                Behaviour::GoalReached,
                format!("at waypoint {}: pausing, {left_s:.1} s left", waypoint + 1),
            )),
            GoalState::Seeking {
                waypoint,
                relative,
                distance,
                ..
            } if relative.0.is_finite() => {
                let mut rel = relative.0;
                if params.full() {
                    // The direction was computed with the heading at its stamp; the robot
                    // has turned since.
                    let then = odom.pose_at(goal.stamp).theta;
                    rel = wrap_pi(rel - wrap_pi(theta - then));
                }
                self.last_seek = Some(LastSeek {
                    relative: rel,
                    theta,
                    at: now,
                    waypoint: *waypoint,
                });
                Aim::Goal(GoalView {
                    relative: rel,
                    distance: Some(distance.0).filter(|d| d.is_finite() && *d >= 0.0),
                    waypoint: *waypoint,
                })
            }
            GoalState::NoFix { .. } | GoalState::Seeking { .. } => {
                match (params.no_fix, self.last_seek) {
                    (NoFixPolicy::KeepHeading, Some(last))
                        if now.saturating_duration_since(last.at).as_secs_f64()
                            <= params.no_fix_timeout_s =>
                    {
                        Aim::KeepHeading(GoalView {
                            relative: wrap_pi(last.relative - wrap_pi(theta - last.theta)),
                            distance: None,
                            waypoint: last.waypoint,
                        })
                    }
                    (NoFixPolicy::KeepHeading, Some(_)) => Aim::Stop(Desire::stop(
                        Behaviour::NoFix,
                        format!(
                            "no trusted fix for more than {} s: stopped",
                            params.no_fix_timeout_s
                        ),
                    )),
                    _ => Aim::Stop(Desire::stop(Behaviour::NoFix, "no trusted fix: stopped")),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scout_types::{Leg, Meters, Radians};

    fn seeking(limit: Option<f64>) -> GoalDirection {
        GoalDirection {
            stamp: Stamp::now(),
            state: GoalState::Seeking {
                waypoint: 0,
                relative: Radians(0.0),
                bearing_deg: 0.0,
                distance: Meters(10.0),
                leg: Leg {
                    speed_limit_mps: limit,
                    ..Leg::default()
                },
            },
        }
    }

    fn desire(v: f64, w: f64) -> Desire {
        Desire {
            v,
            w,
            behaviour: Behaviour::GoalSeeking,
            reason: "goal 0°".into(),
        }
    }

    #[test]
    fn a_waypoint_speed_limit_slows_on_the_same_arc() {
        let d = within_speed_limit(desire(0.8, 0.4), &seeking(Some(0.4)));
        assert_eq!((d.v, d.w), (0.4, 0.2));
        assert!(
            d.reason.ends_with("waypoint speed limit 0.4 m/s"),
            "{}",
            d.reason
        );
        // Slower already, backing off, turning in place, or no limit: unchanged.
        for (v, w, limit) in [
            (0.3, 0.1, Some(0.4)),
            (-0.2, 0.0, Some(0.1)),
            (0.0, 0.5, Some(0.1)),
            (0.8, 0.4, None),
        ] {
            let d = within_speed_limit(desire(v, w), &seeking(limit));
            assert_eq!((d.v, d.w), (v, w));
        }
        let paused = GoalDirection {
            stamp: Stamp::now(),
            state: GoalState::Paused {
                waypoint: 0,
                left_s: 1.0,
            },
        };
        assert_eq!(within_speed_limit(desire(0.8, 0.0), &paused).v, 0.8);
    }
}
