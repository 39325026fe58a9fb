//! Line tracking: the robot follows the line from the previous waypoint (the first leg: from
//! where the mission started) to the active one, instead of aiming straight at the waypoint
//! from wherever it is.
//!
//! The steering point is ArduPilot's L1 construction: the point where a circle of radius
//! `mission.lookahead_m` around the robot meets the line ahead of it (the foot of the
//! perpendicular when the robot is farther off than that), never past the waypoint. The
//! robot closes a cross-track error e at the angle atan(e / √(L² − e²)), so after an
//! avoidance manoeuvre it turns back onto the line and does not cut the corner to the
//! waypoint. ArduPilot (`AP_L1_Control`) adds a term for the rate of the cross-track error;
//! here the arbiter's turn-rate shaping and the robot's low speed damp it enough.
//!
//! Sans-I/O and pure: [`aim`] is plane geometry; [`LineTracker`] keeps the mission's start
//! and the lengths of its legs, and turns positions into the bearing to steer and the
//! [`Leg`] the navigator reports.

use crate::geodesy::{self, BearingDistance};
use scout_types::config::{MissionParams, TrackMode};
use scout_types::{GeoPoint, Leg, Mission};

/// Beyond this distance to the waypoint the line on the plane is no longer the route (a
/// degree of bearing off at some tens of km): the robot steers the geodesic at it, m.
pub const PLANE_MAX_M: f64 = 5_000.0;

/// Where to steer on a line, in a local east-north plane (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineAim {
    /// The steering point.
    pub point: [f64; 2],
    /// Signed distance of the robot from the line, positive to its right (looking from
    /// `from` to `to`), m.
    pub xtrack_m: f64,
    /// The robot's projection on the line, from `from`, m (negative behind it).
    pub along_m: f64,
}

/// The L1 steering point on the line `from` → `to` for a robot at `robot`, `lookahead_m`
/// ahead (all in one east-north plane, m). A line of no length aims at `to`.
pub fn aim(from: [f64; 2], to: [f64; 2], robot: [f64; 2], lookahead_m: f64) -> LineAim {
    let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
    let len = dx.hypot(dy);
    // Also a NaN length (a NaN position) aims at `to`.
    if len.is_nan() || len <= 1e-6 {
        return LineAim {
            point: to,
            xtrack_m: 0.0,
            along_m: 0.0,
        };
    }
    let (ux, uy) = (dx / len, dy / len);
    let (rx, ry) = (robot[0] - from[0], robot[1] - from[1]);
    let along = rx * ux + ry * uy;
    // East-north is a right-handed frame with z up: u × r > 0 is to the left of the line.
    let xtrack = -(ux * ry - uy * rx);
    let l = lookahead_m.max(0.0);
    let ahead = if xtrack.abs() < l {
        (l * l - xtrack * xtrack).sqrt()
    } else {
        0.0
    };
    let s = (along + ahead).clamp(0.0, len);
    LineAim {
        point: [from[0] + ux * s, from[1] + uy * s],
        xtrack_m: xtrack,
        along_m: along,
    }
}

/// Signed cross-track distance of `p` from the line `from` → `to` (positive to its right),
/// m, in one east-north plane; 0 for a line of no length. The simulator measures the truth
/// with it.
pub fn cross_track(from: [f64; 2], to: [f64; 2], p: [f64; 2]) -> f64 {
    aim(from, to, p, 0.0).xtrack_m
}

/// The line tracking's state for one mission: where it started, and how long the legs
/// after each waypoint are.
#[derive(Debug, Clone)]
pub struct LineTracker {
    params: MissionParams,
    /// Where the robot was when the mission (this revision) got its first trusted fix: the
    /// start of the first leg.
    start: Option<GeoPoint>,
    /// `tail_m[i]`: along the route from waypoint `i` to the last one, m.
    tail_m: Vec<f64>,
}

impl LineTracker {
    pub fn new(params: &MissionParams) -> Self {
        Self {
            params: params.clone(),
            start: None,
            tail_m: Vec::new(),
        }
    }

    /// New parameters (live config); the mission's start is kept.
    pub fn set_params(&mut self, params: &MissionParams) {
        self.params = params.clone();
    }

    /// A new mission: the start is taken again at the next fix.
    pub fn reset(&mut self, mission: &Mission) {
        self.start = None;
        let n = mission.waypoints.len();
        self.tail_m = vec![0.0; n];
        for i in (0..n.saturating_sub(1)).rev() {
            let leg = geodesy::ellipsoid_inverse(mission.waypoints[i], mission.waypoints[i + 1]);
            self.tail_m[i] = self.tail_m[i + 1] + leg.distance_m;
        }
    }

    /// The start of the first leg, if the mission has had a fix.
    pub fn start(&self) -> Option<GeoPoint> {
        self.start
    }

    /// The bearing to steer (degrees from true north) and the [`Leg`] of a robot at
    /// `position` seeking waypoint `active` of `mission`, `to_goal` being its bearing and
    /// distance to that waypoint; with line tracking also where the leg's start lies from
    /// the robot (the navigator turns it into the leg's [`LegLine`](scout_types::LegLine)
    /// for the planner).
    pub fn steer(
        &mut self,
        mission: &Mission,
        active: usize,
        position: GeoPoint,
        to_goal: BearingDistance,
    ) -> (f64, Leg, Option<BearingDistance>) {
        let start = *self.start.get_or_insert(position);
        let tail = self.tail_m.get(active).copied().unwrap_or(0.0);
        let mut leg = Leg {
            xtrack_m: None,
            remaining_m: to_goal.distance_m + tail,
            speed_limit_mps: mission.options(active).speed_mps,
            aim_m: None,
            line: None,
        };
        let Some(&to) = mission.waypoints.get(active) else {
            return (to_goal.bearing_deg, leg, None);
        };
        if self.params.track == TrackMode::Direct || to_goal.distance_m > PLANE_MAX_M {
            return (to_goal.bearing_deg, leg, None);
        }
        let from = match active.checked_sub(1) {
            Some(prev) => mission.waypoints.get(prev).copied().unwrap_or(start),
            None => start,
        };
        // The line is drawn on the plane at the waypoint (exact where it matters most; on a
        // leg of a few hundred metres the plane and the geodesic agree within centimetres).
        let plane = |p: GeoPoint| {
            let (e, n) = geodesy::east_north(to, p);
            [e, n]
        };
        let robot = plane(position);
        let from = plane(from);
        let a = aim(from, [0.0, 0.0], robot, self.params.lookahead_m);
        leg.xtrack_m = Some(a.xtrack_m);
        let (de, dn) = (a.point[0] - robot[0], a.point[1] - robot[1]);
        leg.aim_m = Some(de.hypot(dn));
        let bearing = if de.hypot(dn) < 1e-6 || a.point == [0.0, 0.0] {
            // At the waypoint's own point, the geodesic is the exact bearing.
            to_goal.bearing_deg
        } else {
            scout_types::angle::wrap_deg_360(de.atan2(dn).to_degrees())
        };
        let (fe, fn_) = (from[0] - robot[0], from[1] - robot[1]);
        let start = BearingDistance {
            bearing_deg: scout_types::angle::wrap_deg_360(fe.atan2(fn_).to_degrees()),
            distance_m: fe.hypot(fn_),
        };
        (bearing, leg, Some(start))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geodesy::offset;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn on_the_line_the_aim_is_the_lookahead_ahead() {
        let a = aim([0.0, 0.0], [0.0, 100.0], [0.0, 10.0], 3.0);
        assert_eq!(a.point, [0.0, 13.0]);
        assert_eq!(a.xtrack_m, 0.0);
        assert_eq!(a.along_m, 10.0);
    }

    #[test]
    fn off_the_line_it_turns_back_at_the_l1_angle() {
        // 1 m right (east) of a line due north, look-ahead 2 m: aim √3 m ahead on the line.
        let a = aim([0.0, 0.0], [0.0, 100.0], [1.0, 10.0], 2.0);
        assert!(close(a.xtrack_m, 1.0, 1e-12), "{a:?}");
        assert!(close(a.point[0], 0.0, 1e-12) && close(a.point[1], 10.0 + 3f64.sqrt(), 1e-12));
        // Left is negative; beyond the look-ahead the aim is the foot of the perpendicular.
        let b = aim([0.0, 0.0], [0.0, 100.0], [-5.0, 10.0], 2.0);
        assert!(close(b.xtrack_m, -5.0, 1e-12));
        assert_eq!(b.point, [0.0, 10.0]);
        assert_eq!(cross_track([0.0, 0.0], [10.0, 0.0], [3.0, -2.0]), 2.0);
    }

    #[test]
    fn near_the_end_the_aim_is_the_waypoint_and_a_point_line_aims_at_it() {
        let a = aim([0.0, 0.0], [0.0, 100.0], [0.5, 99.0], 3.0);
        assert_eq!(a.point, [0.0, 100.0]);
        let b = aim([5.0, 5.0], [5.0, 5.0], [0.0, 0.0], 3.0);
        assert_eq!(b.point, [5.0, 5.0]);
        // Behind the start of the line it aims no farther back than the start.
        let c = aim([0.0, 0.0], [0.0, 100.0], [0.0, -20.0], 3.0);
        assert_eq!(c.point, [0.0, 0.0]);
    }

    fn mission(points: Vec<GeoPoint>) -> Mission {
        Mission {
            waypoints: points,
            options: Vec::new(),
            revision: 1,
        }
    }

    #[test]
    fn the_tracker_steers_back_to_the_line_and_counts_the_route_left() {
        let home = GeoPoint::new(48.0, 11.0).unwrap();
        let a = offset(home, 0.0, 50.0);
        let b = offset(home, 50.0, 50.0);
        let m = mission(vec![a, b]);
        let mut t = LineTracker::new(&MissionParams {
            track: TrackMode::Line,
            ..MissionParams::default()
        });
        t.reset(&m);
        // The first fix is the start: on the line, steer straight at the waypoint.
        let to_a = geodesy::ellipsoid_inverse(home, a);
        let (bearing, leg, start) = t.steer(&m, 0, home, to_a);
        // The robot stands at the leg's start.
        assert!(start.is_some_and(|s| s.distance_m < 1e-6), "{start:?}");
        assert!(
            close(bearing, 0.0, 0.01) || close(bearing, 360.0, 0.01),
            "{bearing}"
        );
        assert!(close(leg.xtrack_m.unwrap(), 0.0, 1e-6), "{leg:?}");
        assert!(close(leg.remaining_m, 100.0, 0.05), "{leg:?}");
        assert_eq!(t.start(), Some(home));
        // 2 m east of the line, 20 m up it: steer back west of north.
        let p = offset(home, 2.0, 20.0);
        let to_a = geodesy::ellipsoid_inverse(p, a);
        let (bearing, leg, start) = t.steer(&m, 0, p, to_a);
        // The start lies 2 m west and 20 m south of it.
        let start = start.unwrap();
        assert!(close(start.distance_m, 404f64.sqrt(), 0.01), "{start:?}");
        let back = 180.0 + 2.0f64.atan2(20.0).to_degrees();
        assert!(close(start.bearing_deg, back, 0.1), "{start:?} vs {back}");
        assert!(close(leg.xtrack_m.unwrap(), 2.0, 0.01), "{leg:?}");
        // L1 with a 3 m look-ahead: back at atan(2 / √(3² − 2²)) west of the line.
        let l1 = 360.0 - 2.0f64.atan2(5.0f64.sqrt()).to_degrees();
        assert!(close(bearing, l1, 0.1), "{bearing} vs {l1}");
        // The direct mode steers at the waypoint.
        let mut d = LineTracker::new(&MissionParams {
            track: TrackMode::Direct,
            ..MissionParams::default()
        });
        d.reset(&m);
        let (bearing, leg, start) = d.steer(&m, 0, p, to_a);
        assert_eq!(start, None);
        assert_eq!(bearing, to_a.bearing_deg);
        assert_eq!(leg.xtrack_m, None);
        // The second leg runs from waypoint a to b (due east): 3 m south of it is to its right.
        let q = offset(home, 20.0, 47.0);
        let to_b = geodesy::ellipsoid_inverse(q, b);
        let (_, leg, start) = t.steer(&m, 1, q, to_b);
        // Its start is waypoint a, 3 m north and 20 m west.
        assert!(
            close(start.unwrap().distance_m, 409f64.sqrt(), 0.01),
            "{start:?}"
        );
        assert!(close(leg.xtrack_m.unwrap(), 3.0, 0.01), "{leg:?}");
        assert!(close(leg.remaining_m, to_b.distance_m, 1e-9));
    }
}
