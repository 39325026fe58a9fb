//! The GPS goal navigator: from the pose estimate (or, without one, the trusted fix and the
//! compass) and the mission, the direction to the active waypoint in the robot frame.
//!
//! Sans-I/O: [`GoalNavigator::step`] takes the latest inputs and the time and returns a
//! [`GoalDirection`]; the actor calls it whenever an input changes and on a tick (so that a
//! fix that grows old turns into [`GoalState::NoFix`] even when nothing else arrives).

use crate::geodesy::{self, BearingDistance};
use crate::track::LineTracker;
use scout_types::angle::{bearing_to_robot_rad, true_heading_deg};
use scout_types::config::{GpsParams, MissionParams};
use scout_types::pose::{PoseEstimate, outage_allows};
use scout_types::{
    GeoPoint, GoalDirection, GoalState, GpsFix, Heading, LegLine, Meters, Mission, Radians, Stamp,
};
use std::time::Duration;

/// A compass reading and when it was measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingReading {
    pub heading: Heading,
    pub stamp: Stamp,
}

/// The goal navigator's state: which mission it follows and which waypoint is active.
#[derive(Debug, Clone)]
pub struct GoalNavigator {
    params: GpsParams,
    /// Revision of the mission the waypoint index refers to.
    revision: Option<u64>,
    waypoints: Vec<GeoPoint>,
    active: usize,
    /// The mission as last seen (its waypoints' options), for the line tracking and pauses.
    mission: Mission,
    track: LineTracker,
    /// Paused at this waypoint until then (its `pause_s`).
    pause: Option<(usize, Stamp)>,
    arrival: Option<Arrival>,
    /// Stopped by the outage policy: the estimate's count of used fixes when its ellipse
    /// reached the limit. The stop holds until a fix is used again, not only until the
    /// ellipse shrinks: standing, compass readings and the speed over ground narrow it a
    /// little, and without this the robot crept on and stopped again and again.
    outage_hold: Option<u64>,
}

/// A pose estimate as the navigator steers on it, with the outage policy's limit
/// (`pose.outage_ellipse_m`).
#[derive(Debug, Clone, Copy)]
pub struct PoseReading<'a> {
    pub estimate: &'a PoseEstimate,
    pub outage_ellipse_m: f64,
}

/// A waypoint reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrival {
    pub waypoint: usize,
    /// The distance to the waypoint the position said, m.
    pub distance_m: f64,
    /// The semi-major axis of the estimate's 95 % ellipse then, m (`None`: on a raw fix).
    pub accuracy_m: Option<f64>,
}

/// Where the navigator's position and heading come from at one step.
struct Source<'a> {
    stamp: Stamp,
    position: GeoPoint,
    accuracy_m: Option<f64>,
    /// The raw fix, when steering on it (its heading is the compass's or the fix's HDT).
    fix: Option<&'a GpsFix>,
    /// True bearing and its stamp, from the estimate.
    heading: Option<(f64, Stamp)>,
}

impl GoalNavigator {
    pub fn new(params: &GpsParams) -> Self {
        Self {
            params: params.clone(),
            revision: None,
            waypoints: Vec::new(),
            active: 0,
            mission: Mission::default(),
            track: LineTracker::new(&MissionParams::default()),
            pause: None,
            arrival: None,
            outage_hold: None,
        }
    }

    /// Takes new `[mission]` parameters (line tracking); the mission progress is kept.
    pub fn set_mission_params(&mut self, params: &MissionParams) {
        self.track.set_params(params);
    }

    /// Where the mission's first leg starts (its first trusted fix), once it has had one.
    pub fn mission_start(&self) -> Option<GeoPoint> {
        self.track.start()
    }

    /// Takes new parameters (live config); the mission progress is kept.
    pub fn set_params(&mut self, params: &GpsParams) {
        self.params = params.clone();
    }

    /// Index of the active waypoint (equals the number of waypoints once all are reached).
    pub fn active_waypoint(&self) -> usize {
        self.active
    }

    /// One decision on the raw fix alone ([`GoalNavigator::step_on`] without an estimate):
    /// what `scout nav goal` and a stack without a pose estimate steer on.
    pub fn step(
        &mut self,
        fix: Option<&GpsFix>,
        heading: Option<HeadingReading>,
        mission: &Mission,
        now: Stamp,
    ) -> GoalDirection {
        self.step_on(fix, heading, None, mission, now)
    }

    /// One decision. With a pose estimate, position and heading come from it, and so does the
    /// no-fix policy: the robot goes on while the estimate is younger than
    /// `gps.max_fix_age_s` and its 95 % ellipse is below `pose.outage_ellipse_m`, with or
    /// without a fix in force (an outage is dead-reckoned). Without one, `fix` is the latest
    /// fix (trusted or not) and `heading` the latest compass reading; a fix that is untrusted
    /// or older than `gps.max_fix_age_s`, or a compass reading that old, gives
    /// [`GoalState::NoFix`]. Arrival needs only the position; with an estimate it also needs
    /// the 95 % ellipse to be no wider than the arrival radius, so that the robot is where it
    /// thinks (until then it waits, `NoFix`), and it keeps the accuracy reached
    /// ([`GoalNavigator::arrival`]).
    pub fn step_on(
        &mut self,
        fix: Option<&GpsFix>,
        heading: Option<HeadingReading>,
        pose: Option<PoseReading<'_>>,
        mission: &Mission,
        now: Stamp,
    ) -> GoalDirection {
        if self.revision != Some(mission.revision) || self.waypoints != mission.waypoints {
            // A new mission (or an edited one) starts again at its first waypoint.
            self.revision = Some(mission.revision);
            self.waypoints.clone_from(&mission.waypoints);
            self.active = 0;
            self.mission.clone_from(mission);
            self.track.reset(mission);
            self.pause = None;
            self.arrival = None;
        }
        if self.waypoints.is_empty() {
            return GoalDirection {
                stamp: now,
                state: GoalState::Idle,
            };
        }
        if let Some(paused) = self.paused(now) {
            return paused;
        }
        if self.active >= self.waypoints.len() {
            return GoalDirection {
                stamp: now,
                state: GoalState::Reached,
            };
        }
        let max_age = Duration::from_secs_f64(self.params.max_fix_age_s.max(0.0));
        let fresh = |stamp: Stamp| now.saturating_duration_since(stamp) <= max_age;
        let source = match pose {
            Some(p) => {
                let e = p.estimate;
                if !fresh(e.stamp) {
                    return self.no_fix(now);
                }
                let used = e.counters.gps_used;
                // Another count: a fix was used since (or the estimator started anew).
                if self.outage_hold.is_some_and(|n| used != n) {
                    self.outage_hold = None;
                }
                if !outage_allows(Some(e), p.outage_ellipse_m) && self.outage_hold.is_none() {
                    self.outage_hold = Some(used);
                }
                if self.outage_hold.is_some() {
                    return self.no_fix(now);
                }
                Source {
                    stamp: e.stamp,
                    position: e.position,
                    accuracy_m: Some(e.ellipse.semi_major_m),
                    fix: None,
                    heading: Some((e.heading_deg, e.stamp)),
                }
            }
            None => {
                let Some((fix, position)) = fix
                    .filter(|f| f.trusted && fresh(f.stamp))
                    .and_then(|f| f.position.map(|p| (f, p)))
                else {
                    return self.no_fix(now);
                };
                Source {
                    stamp: fix.stamp,
                    position,
                    accuracy_m: None,
                    fix: Some(fix),
                    heading: None,
                }
            }
        };
        let position = source.position;

        // Advance past every waypoint already within its arrival radius (and, with an
        // estimate, known to be: its 95 % ellipse no wider than the radius), pausing at one
        // that asks for it.
        let mut to_goal = self.bearing_distance(position);
        while to_goal.distance_m <= self.radius(self.active) {
            let radius = self.radius(self.active);
            if source.accuracy_m.is_some_and(|a| a.is_nan() || a > radius) {
                return self.no_fix(now);
            }
            self.arrival = Some(Arrival {
                waypoint: self.active,
                distance_m: to_goal.distance_m,
                accuracy_m: source.accuracy_m,
            });
            if let Some(pause_s) = self
                .mission
                .options(self.active)
                .pause_s
                .filter(|s| *s > 0.0)
            {
                self.pause = Some((self.active, source.stamp + Duration::from_secs_f64(pause_s)));
                if let Some(paused) = self.paused(now) {
                    return paused;
                }
                // A pause already over (an old fix): `paused` has moved on to the next one.
            } else {
                self.active += 1;
            }
            if self.active >= self.waypoints.len() {
                return GoalDirection {
                    stamp: source.stamp,
                    state: GoalState::Reached,
                };
            }
            to_goal = self.bearing_distance(position);
        }

        let true_heading = match (source.heading, source.fix) {
            (Some(h), _) => Some(h),
            (None, Some(fix)) => {
                let compass = heading.filter(|h| fresh(h.stamp)).map(|h| {
                    (
                        true_heading_deg(
                            h.heading.magnetic_deg,
                            self.params.declination(fix.magnetic_variation_deg),
                            self.params.mount_offset_deg,
                        ),
                        h.stamp,
                    )
                });
                // A dual-antenna receiver's HDT is already true; it stands in for a failed
                // compass.
                compass.or_else(|| fix.true_heading_deg.map(|h| (h, fix.stamp)))
            }
            (None, None) => None,
        };
        let Some((true_heading, heading_stamp)) = true_heading else {
            return self.no_fix(now);
        };
        let (bearing_deg, mut leg, start) =
            self.track
                .steer(&self.mission, self.active, position, to_goal);
        leg.line = start.map(|start| LegLine {
            to_rad: bearing_to_robot_rad(to_goal.bearing_deg, true_heading),
            from_rad: bearing_to_robot_rad(start.bearing_deg, true_heading),
            from_m: start.distance_m,
        });
        GoalDirection {
            stamp: source.stamp.min(heading_stamp),
            state: GoalState::Seeking {
                waypoint: self.active,
                relative: Radians(bearing_to_robot_rad(bearing_deg, true_heading)),
                bearing_deg,
                distance: Meters(to_goal.distance_m),
                leg,
            },
        }
    }

    /// The arrival radius of waypoint `i`: its own, else `gps.arrival_radius_m`.
    fn radius(&self, i: usize) -> f64 {
        self.mission
            .options(i)
            .radius_m
            .unwrap_or(self.params.arrival_radius_m)
    }

    /// While a pause lasts, the state that says so; once it is over, the waypoint after it
    /// becomes active.
    fn paused(&mut self, now: Stamp) -> Option<GoalDirection> {
        let (waypoint, until) = self.pause?;
        if now < until {
            return Some(GoalDirection {
                stamp: now,
                state: GoalState::Paused {
                    waypoint,
                    left_s: until.saturating_duration_since(now).as_secs_f64(),
                },
            });
        }
        self.pause = None;
        self.active = self.active.max(waypoint + 1);
        None
    }

    /// The last waypoint reached: how close the estimate said it was, and how sure.
    pub fn arrival(&self) -> Option<Arrival> {
        self.arrival
    }

    fn bearing_distance(&self, position: GeoPoint) -> BearingDistance {
        match self.waypoints.get(self.active) {
            Some(&goal) => geodesy::inverse(position, goal, self.params.geodesy),
            None => BearingDistance {
                bearing_deg: 0.0,
                distance_m: 0.0,
            },
        }
    }

    fn no_fix(&self, now: Stamp) -> GoalDirection {
        GoalDirection {
            stamp: now,
            state: GoalState::NoFix {
                waypoint: self.active,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geodesy::{ellipsoid_inverse, offset};
    use scout_types::FixQuality;
    use scout_types::angle::wrap_deg_180;
    use scout_types::config::Geodesy;

    fn p(lat: f64, lon: f64) -> GeoPoint {
        GeoPoint {
            lat_deg: lat,
            lon_deg: lon,
        }
    }

    fn fix(at: GeoPoint, stamp: Stamp) -> GpsFix {
        GpsFix {
            stamp,
            utc_time_s: Some(0.0),
            position: Some(at),
            altitude: None,
            quality: FixQuality::Gps,
            satellites: Some(10),
            hdop: Some(0.9),
            course_deg: None,
            speed: None,
            true_heading_deg: None,
            magnetic_variation_deg: None,
            trusted: true,
            distrust: None,
        }
    }

    fn compass(deg: f64, stamp: Stamp) -> Option<HeadingReading> {
        Some(HeadingReading {
            heading: Heading { magnetic_deg: deg },
            stamp,
        })
    }

    fn mission(points: &[GeoPoint], revision: u64) -> Mission {
        Mission {
            waypoints: points.to_vec(),
            options: Vec::new(),
            revision,
        }
    }

    fn seeking(g: &GoalDirection) -> (usize, f64, f64, f64) {
        match g.state {
            GoalState::Seeking {
                waypoint,
                relative,
                bearing_deg,
                distance,
                ..
            } => (waypoint, relative.deg(), bearing_deg, distance.0),
            ref other => panic!("expected Seeking, got {other:?}"),
        }
    }

    /// The seed's bearing: atan2(Δlon, Δlat) in degrees, as if a degree were as long east as
    /// north.
    fn seed_bearing(from: GeoPoint, to: GeoPoint) -> f64 {
        (to.lon_deg - from.lon_deg)
            .atan2(to.lat_deg - from.lat_deg)
            .to_degrees()
    }

    /// The seed's wrap-around: `if (fabs(tmp) > 180) tmp = fabs(tmp) - 360`.
    fn seed_wrap(tmp: f64) -> f64 {
        if tmp.abs() > 180.0 {
            tmp.abs() - 360.0
        } else {
            tmp
        }
    }

    /// The seed's arrival test: within 3·10⁻⁴ degrees on each axis.
    fn seed_arrived(at: GeoPoint, goal: GeoPoint) -> bool {
        (at.lat_deg - goal.lat_deg).abs() < 3e-4 && (at.lon_deg - goal.lon_deg).abs() < 3e-4
    }

    #[test]
    fn an_outage_stop_holds_until_a_fix_is_used_again() {
        let t0 = Stamp::now();
        let here = p(51.0, 7.0);
        let goal = offset(here, 0.0, 100.0);
        let m = mission(&[goal], 1);
        let mut nav = GoalNavigator::new(&GpsParams::default());
        // An estimate whose ellipse has the semi-major axis `a`, having used `used` fixes.
        let estimate = |a: f64, used: u64, at: Stamp| {
            let v = (a * a) / scout_types::pose::CHI2_2D_95;
            let mut e = PoseEstimate::standing(at, here, 0.0, [[v, 0.0], [0.0, v]]);
            e.counters.gps_used = used;
            e
        };
        let step = |nav: &mut GoalNavigator, a: f64, used: u64, k: u64| {
            let at = t0 + Duration::from_millis(100 * k);
            let e = estimate(a, used, at);
            let reading = PoseReading {
                estimate: &e,
                outage_ellipse_m: 3.0,
            };
            nav.step_on(None, None, Some(reading), &m, at).state
        };
        let seeks = |s: &GoalState| matches!(s, GoalState::Seeking { .. });
        assert!(seeks(&step(&mut nav, 1.0, 10, 0)), "within the limit");
        // The outage: the ellipse grows past the limit, and the robot stops.
        assert!(!seeks(&step(&mut nav, 3.2, 10, 1)));
        // Standing, it narrows again below the limit: still stopped, no fix was used.
        assert!(!seeks(&step(&mut nav, 2.8, 10, 2)));
        assert!(!seeks(&step(&mut nav, 1.5, 10, 3)));
        // A fix used: on again.
        assert!(seeks(&step(&mut nav, 1.0, 11, 4)));
        assert!(seeks(&step(&mut nav, 1.2, 11, 5)));
    }

    #[test]
    fn mistake_1_longitude_shrinks_with_latitude() {
        // At 51°N a goal 500 m east and 500 m north is due north-east: 45°.
        let now = Stamp::now();
        let here = p(51.0, 7.0);
        let goal = offset(here, 500.0, 500.0);
        let seed = seed_bearing(here, goal);
        assert!((seed - 58.0).abs() < 0.5, "the seed says {seed}");
        for geodesy in [Geodesy::Ellipsoid, Geodesy::Plane] {
            let params = GpsParams {
                geodesy,
                ..GpsParams::default()
            };
            let mut nav = GoalNavigator::new(&params);
            let g = nav.step(
                Some(&fix(here, now)),
                compass(0.0, now),
                &mission(&[goal], 1),
                now,
            );
            let (_, relative, bearing, distance) = seeking(&g);
            assert!((bearing - 45.0).abs() < 0.05, "{geodesy:?}: {bearing}");
            assert!((distance - 707.1).abs() < 0.5, "{distance}");
            // Facing north, the goal is 45° to the right: negative in the robot frame.
            assert!((relative + 45.0).abs() < 0.05);
            assert!((seed - bearing).abs() > 10.0);
        }
    }

    #[test]
    fn mistake_2_wrap_keeps_the_sign() {
        // Bearing 10°, heading 210°: bearing − heading = −200°, i.e. 160° clockwise, so the
        // goal is 160° to the right (−160° CCW in the robot frame). The seed got −160° (to the
        // left after its sign flip).
        let now = Stamp::now();
        let here = p(48.0, 11.0);
        let goal = offset(
            here,
            1000.0 * 10f64.to_radians().sin(),
            1000.0 * 10f64.to_radians().cos(),
        );
        let mut nav = GoalNavigator::new(&GpsParams::default());
        let g = nav.step(
            Some(&fix(here, now)),
            compass(210.0, now),
            &mission(&[goal], 1),
            now,
        );
        let (_, relative, bearing, _) = seeking(&g);
        assert!((bearing - 10.0).abs() < 0.01);
        let cw = wrap_deg_180(bearing - 210.0);
        assert!((cw - 160.0).abs() < 0.01);
        assert!((relative + 160.0).abs() < 0.01, "{relative}");
        let seed = seed_wrap(bearing - 210.0);
        assert!((seed + 160.0).abs() < 0.01, "the seed's wrap gives {seed}");
        assert!((seed - cw).abs() > 300.0);
    }

    #[test]
    fn mistake_3_arrival_radius_in_metres() {
        // 20 m east of the goal at 51°N: the seed's 3e-4° box says "arrived" (it spans about
        // 21 m east-west and 33 m north-south); a 1.5 m radius does not.
        let now = Stamp::now();
        let goal = p(51.0, 7.0);
        let here = offset(goal, 20.0, 0.0);
        assert!(seed_arrived(here, goal));
        let mut nav = GoalNavigator::new(&GpsParams::default());
        let m = mission(&[goal], 1);
        let g = nav.step(Some(&fix(here, now)), compass(0.0, now), &m, now);
        let (_, _, _, d) = seeking(&g);
        assert!((d - 20.0).abs() < 0.01);
        // 30 m north is also "arrived" for the seed; 1.2 m off is arrived for us.
        assert!(seed_arrived(offset(goal, 0.0, 30.0), goal));
        let g = nav.step(
            Some(&fix(offset(goal, 0.7, -1.0), now)),
            compass(0.0, now),
            &m,
            now,
        );
        assert_eq!(g.state, GoalState::Reached);
        // The radius is the config's.
        let mut wide = GoalNavigator::new(&GpsParams {
            arrival_radius_m: 25.0,
            ..GpsParams::default()
        });
        let g = wide.step(Some(&fix(here, now)), compass(0.0, now), &m, now);
        assert_eq!(g.state, GoalState::Reached);
    }

    #[test]
    fn mistake_4_declination_and_mount_offset_applied() {
        // Goal due east (true 90°). The compass reads 80° magnetic, the declination is +10°
        // east: the robot faces true east, so the goal is straight ahead. The seed compared the
        // magnetic reading with the true bearing and steered 10° off.
        let now = Stamp::now();
        let here = p(51.0, 7.0);
        let goal = offset(here, 800.0, 0.0);
        let params = GpsParams {
            declination_deg: 10.0,
            ..GpsParams::default()
        };
        let mut nav = GoalNavigator::new(&params);
        let m = mission(&[goal], 1);
        let (_, relative, bearing, _) =
            seeking(&nav.step(Some(&fix(here, now)), compass(80.0, now), &m, now));
        assert!((bearing - 90.0).abs() < 0.01);
        assert!(relative.abs() < 0.01, "{relative}");
        let seed_relative = -(bearing - 80.0);
        assert!((seed_relative + 10.0).abs() < 0.01);
        // With a mount offset of −5° the robot faces true 85°: the goal is 5° to the right.
        nav.set_params(&GpsParams {
            declination_deg: 10.0,
            mount_offset_deg: -5.0,
            ..GpsParams::default()
        });
        let (_, relative, _, _) =
            seeking(&nav.step(Some(&fix(here, now)), compass(80.0, now), &m, now));
        assert!((relative + 5.0).abs() < 0.01, "{relative}");
    }

    #[test]
    fn waypoints_in_order_then_reached() {
        let now = Stamp::now();
        let start = p(51.0, 7.0);
        let a = offset(start, 0.0, 100.0);
        let b = offset(start, 100.0, 100.0);
        let m = mission(&[a, b], 3);
        let mut nav = GoalNavigator::new(&GpsParams::default());
        let (w, rel, bearing, _) =
            seeking(&nav.step(Some(&fix(start, now)), compass(0.0, now), &m, now));
        assert_eq!(w, 0);
        assert!(bearing.abs() < 0.01 || (bearing - 360.0).abs() < 0.01);
        assert!(rel.abs() < 0.01);
        // At a: waypoint b becomes active, due east: 90° to the right.
        let (w, rel, _, d) = seeking(&nav.step(
            Some(&fix(offset(a, 0.5, 0.0), now)),
            compass(0.0, now),
            &m,
            now,
        ));
        assert_eq!(w, 1);
        assert!((rel + 90.0).abs() < 0.5 && (d - 99.5).abs() < 0.1);
        // Going back toward a does not make a active again.
        let (w, _, _, _) = seeking(&nav.step(
            Some(&fix(offset(a, 0.0, -10.0), now)),
            compass(0.0, now),
            &m,
            now,
        ));
        assert_eq!(w, 1);
        let g = nav.step(Some(&fix(b, now)), compass(0.0, now), &m, now);
        assert_eq!(g.state, GoalState::Reached);
        // Still reached without a fix.
        assert_eq!(nav.step(None, None, &m, now).state, GoalState::Reached);
        // A new revision starts again at the first waypoint.
        let m2 = mission(&[a, b], 4);
        let (w, _, _, _) = seeking(&nav.step(Some(&fix(start, now)), compass(0.0, now), &m2, now));
        assert_eq!(w, 0);
        // An empty mission is idle.
        assert_eq!(
            nav.step(
                Some(&fix(start, now)),
                compass(0.0, now),
                &mission(&[], 5),
                now
            )
            .state,
            GoalState::Idle
        );
    }

    #[test]
    fn skips_waypoints_already_within_radius() {
        let now = Stamp::now();
        let start = p(51.0, 7.0);
        let far = offset(start, 0.0, 50.0);
        let m = mission(&[offset(start, 0.3, 0.0), offset(start, -0.5, 0.2), far], 1);
        let mut nav = GoalNavigator::new(&GpsParams::default());
        let (w, _, _, _) = seeking(&nav.step(Some(&fix(start, now)), compass(0.0, now), &m, now));
        assert_eq!(w, 2);
    }

    #[test]
    fn no_fix_when_untrusted_stale_or_without_heading() {
        let t0 = Stamp::now();
        let here = p(51.0, 7.0);
        let m = mission(&[offset(here, 0.0, 100.0)], 1);
        let mut nav = GoalNavigator::new(&GpsParams::default());
        let no_fix = GoalState::NoFix { waypoint: 0 };
        assert_eq!(nav.step(None, compass(0.0, t0), &m, t0).state, no_fix);
        let mut untrusted = fix(here, t0);
        untrusted.trusted = false;
        assert_eq!(
            nav.step(Some(&untrusted), compass(0.0, t0), &m, t0).state,
            no_fix
        );
        let mut no_position = fix(here, t0);
        no_position.position = None;
        assert_eq!(
            nav.step(Some(&no_position), compass(0.0, t0), &m, t0).state,
            no_fix
        );
        assert_eq!(nav.step(Some(&fix(here, t0)), None, &m, t0).state, no_fix);
        // Older than max_fix_age_s (2 s): not used.
        let later = t0 + Duration::from_secs_f64(2.5);
        assert_eq!(
            nav.step(Some(&fix(here, t0)), compass(0.0, later), &m, later)
                .state,
            no_fix
        );
        // A stale compass is no heading either.
        assert_eq!(
            nav.step(Some(&fix(here, later)), compass(0.0, t0), &m, later)
                .state,
            no_fix
        );
        // Fresh: seeking, stamped with the older of fix and compass.
        let a = t0 + Duration::from_millis(300);
        let g = nav.step(Some(&fix(here, t0)), compass(0.0, a), &m, a);
        seeking(&g);
        assert_eq!(g.stamp, t0);
        // HDT stands in for a missing compass.
        let mut with_hdt = fix(here, t0);
        with_hdt.true_heading_deg = Some(90.0);
        let (_, rel, _, _) = seeking(&nav.step(Some(&with_hdt), None, &m, t0));
        assert!((rel - 90.0).abs() < 0.01);
    }

    #[test]
    fn ellipsoid_mode_matches_reference_geodesic() {
        let now = Stamp::now();
        let (from, to) = (p(40.6, -73.8), p(51.6, -0.5));
        let mut nav = GoalNavigator::new(&GpsParams::default());
        let (_, _, bearing, distance) = seeking(&nav.step(
            Some(&fix(from, now)),
            compass(0.0, now),
            &mission(&[to], 1),
            now,
        ));
        let r = ellipsoid_inverse(from, to);
        assert_eq!((bearing, distance), (r.bearing_deg, r.distance_m));
        assert!((distance - 5_551_759.400).abs() < 0.01);
    }

    #[test]
    fn each_waypoint_has_its_own_radius_speed_limit_and_pause() {
        use scout_types::WaypointOptions;
        let t0 = Stamp::now();
        let start = p(51.0, 7.0);
        let a = offset(start, 0.0, 20.0);
        let b = offset(start, 0.0, 40.0);
        let m = Mission {
            waypoints: vec![a, b],
            options: vec![
                WaypointOptions {
                    radius_m: Some(4.0),
                    speed_mps: Some(0.3),
                    pause_s: Some(10.0),
                },
                WaypointOptions::default(),
            ],
            revision: 1,
        };
        let mut nav = GoalNavigator::new(&GpsParams::default());
        let g = nav.step(Some(&fix(start, t0)), compass(0.0, t0), &m, t0);
        let GoalState::Seeking { leg, .. } = g.state else {
            panic!("{g:?}")
        };
        assert_eq!(leg.speed_limit_mps, Some(0.3));
        assert!((leg.remaining_m - 40.0).abs() < 0.01, "{leg:?}");
        // 3 m short of a is within its own 4 m radius (the default is 1.5 m): the pause.
        let near = offset(a, 0.0, -3.0);
        let g = nav.step(Some(&fix(near, t0)), compass(0.0, t0), &m, t0);
        assert_eq!(
            g.state,
            GoalState::Paused {
                waypoint: 0,
                left_s: 10.0
            }
        );
        // It lasts, fix or none, then the leg to b begins (without a's speed limit).
        let t5 = t0 + Duration::from_secs(5);
        assert!(matches!(
            nav.step(None, None, &m, t5).state,
            GoalState::Paused { waypoint: 0, left_s } if (left_s - 5.0).abs() < 1e-9
        ));
        let t10 = t0 + Duration::from_secs(10);
        let g = nav.step(Some(&fix(near, t10)), compass(0.0, t10), &m, t10);
        let GoalState::Seeking { waypoint, leg, .. } = g.state else {
            panic!("{g:?}")
        };
        assert_eq!((waypoint, leg.speed_limit_mps), (1, None));
        // b has the default radius: 3 m short is not there yet.
        let g = nav.step(
            Some(&fix(offset(b, 0.0, -3.0), t10)),
            compass(0.0, t10),
            &m,
            t10,
        );
        assert!(
            matches!(g.state, GoalState::Seeking { waypoint: 1, .. }),
            "{g:?}"
        );
    }

    #[test]
    fn on_a_line_it_steers_back_to_the_line_not_at_the_waypoint() {
        let now = Stamp::now();
        let start = p(51.0, 7.0);
        let a = offset(start, 0.0, 100.0);
        let m = mission(&[a], 1);
        let mut nav = GoalNavigator::new(&GpsParams::default());
        nav.set_mission_params(&scout_types::config::MissionParams {
            track: scout_types::config::TrackMode::Line,
            ..Default::default()
        });
        // The first fix is where the line starts.
        let (_, rel, _, _) = seeking(&nav.step(Some(&fix(start, now)), compass(0.0, now), &m, now));
        assert!(rel.abs() < 0.01, "{rel}");
        assert_eq!(nav.mission_start(), Some(start));
        // Pushed 2 m east by an obstacle: back toward the line (left, CCW positive) at the
        // L1 angle for the 3 m look-ahead, far more than the 1.2° to the waypoint itself.
        let off = offset(start, 2.0, 50.0);
        let g = nav.step(Some(&fix(off, now)), compass(0.0, now), &m, now);
        let GoalState::Seeking { relative, leg, .. } = g.state else {
            panic!("{g:?}")
        };
        let l1 = 2.0f64.atan2(5.0f64.sqrt()).to_degrees();
        assert!(
            (relative.deg() - l1).abs() < 0.1,
            "{} vs {l1}",
            relative.deg()
        );
        assert!((leg.xtrack_m.unwrap() - 2.0).abs() < 0.01, "{leg:?}");
        // The leg's line for the planner: the waypoint ahead a little to the left, the start
        // behind a little to the left (CCW positive).
        let line = leg.line.unwrap();
        let to = 2.0f64.atan2(50.0);
        assert!((line.to_rad - to).abs() < 1e-3, "{line:?}");
        assert!(
            (line.from_rad - (std::f64::consts::PI - to)).abs() < 1e-3,
            "{line:?}"
        );
        assert!((line.from_m - 2504f64.sqrt()).abs() < 0.01, "{line:?}");
        // With track = "direct", straight at the waypoint.
        nav.set_mission_params(&scout_types::config::MissionParams {
            track: scout_types::config::TrackMode::Direct,
            ..Default::default()
        });
        let g = nav.step(Some(&fix(off, now)), compass(0.0, now), &m, now);
        let (_, rel, _, _) = seeking(&g);
        assert!(
            (rel - 2.0f64.atan2(50.0).to_degrees()).abs() < 0.05,
            "{rel}"
        );
        assert!(
            matches!(g.state, GoalState::Seeking { leg, .. } if leg.line.is_none()),
            "{g:?}"
        );
    }
}
