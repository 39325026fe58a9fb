//! The state message of the dashboard (`/ws`, `GET /api/state`), schema version
//! [`SCHEMA_VERSION`], documented in `docs/telemetry.md`.
//!
//! [`BusSnapshot::take`] copies the latest value of every channel out of the bus (each borrow
//! held only for the copy, so no writer ever waits on serialisation); [`StateMessage::build`]
//! is a plain function of that snapshot.

use scout_types::angle::{bearing_to_robot_rad, true_heading_deg};
use scout_types::bus::Bus;
use scout_types::config::Config;
use scout_types::health::{GpsHealth, LaserHealth, LinkHealth, TelemetryHealth};
use scout_types::plan::{Plan, PlanState};
use scout_types::pose::{PoseCounters, PoseEstimate};
use scout_types::power::PowerState;
use scout_types::{
    Avoidance, Behaviour, DeadReckoning, DecisionTrace, DriveCommand, EStop, FixQuality, GeoPoint,
    GoalDirection, GoalState, GpsFix, Mission, Scan, Sensors, Stamp, Turn, Ultrasonic,
    WaypointOptions,
};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::Arc;

/// Version of the state and command schema. Bumped on any change a client could notice
/// (renamed or removed field, changed unit); adding a field does not bump it.
pub const SCHEMA_VERSION: u32 = 1;

/// The latest value of every bus channel, copied out.
#[derive(Debug, Clone)]
pub struct BusSnapshot {
    pub config: Arc<Config>,
    pub scan: Option<Arc<Scan>>,
    pub sensors: Option<Sensors>,
    pub fix: Option<GpsFix>,
    pub goal: GoalDirection,
    pub avoidance: Option<Avoidance>,
    pub drive: DriveCommand,
    pub trace: DecisionTrace,
    pub odometry: Option<DeadReckoning>,
    pub plan: Option<Arc<Plan>>,
    pub pose: Option<PoseEstimate>,
    pub power: Option<PowerState>,
    pub estop: EStop,
    pub mission: Mission,
    pub laser_health: LaserHealth,
    pub link_health: LinkHealth,
    pub gps_health: GpsHealth,
    pub telemetry_health: TelemetryHealth,
    pub stall: scout_types::StallStatus,
}

impl BusSnapshot {
    /// Copies every value out of `bus`, holding each lock only for its clone.
    pub fn take(bus: &Bus) -> Self {
        Self {
            config: bus.config.borrow().clone(),
            scan: bus.scan.borrow().clone(),
            sensors: *bus.sensors.borrow(),
            fix: bus.fix.borrow().clone(),
            goal: bus.goal.borrow().clone(),
            avoidance: *bus.avoidance.borrow(),
            drive: *bus.drive.borrow(),
            trace: bus.trace.borrow().clone(),
            odometry: *bus.odometry.borrow(),
            pose: bus.pose.borrow().clone(),
            power: bus.power.borrow().clone(),
            plan: bus.plan.borrow().clone(),
            estop: *bus.estop.borrow(),
            mission: bus.mission.borrow().clone(),
            laser_health: bus.laser_health.borrow().clone(),
            link_health: bus.link_health.borrow().clone(),
            gps_health: bus.gps_health.borrow().clone(),
            telemetry_health: bus.telemetry_health.borrow().clone(),
            stall: bus.stall.borrow().clone(),
        }
    }
}

/// One state message. Field names are the wire schema; see `docs/telemetry.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateMessage {
    /// Always `"state"`.
    #[serde(rename = "type")]
    pub kind: String,
    pub schema: u32,
    /// Increments by one per message produced; a gap means this client missed messages.
    pub seq: u64,
    pub scan: Option<ScanState>,
    pub avoidance: Option<AvoidanceState>,
    /// Present while steering to a waypoint.
    pub goal: Option<GoalView>,
    /// `idle`, `no_fix`, `seeking`, `paused` (at a waypoint with a pause) or `reached`.
    pub goal_state: String,
    /// True heading, degrees clockwise from true north; `None` without a compass reading.
    pub heading_deg: Option<f64>,
    /// The compass reading itself (magnetic).
    pub heading_magnetic_deg: Option<f64>,
    /// Robot-frame direction of true north, degrees CCW (the blue line).
    pub north_deg: Option<f64>,
    pub gps: Option<GpsState>,
    /// Front-left, front, front-right; `None` = no echo (or no sensor frame yet).
    pub ultrasonic_m: [Option<f64>; 3],
    /// Robot-frame axes of the three ultrasonic sensors, degrees CCW.
    pub ultrasonic_axes_deg: [f64; 3],
    pub currents_a: Option<CurrentsState>,
    pub battery_v: Option<f64>,
    /// Age of the newest sensor frame, s.
    pub sensors_age_s: Option<f64>,
    pub drive: DriveState,
    /// The behaviour in control (snake_case name of [`Behaviour`]).
    pub behaviour: Behaviour,
    /// The arbiter's reason for its last decision.
    pub reason: String,
    /// The robot's dead-reckoned pose in the odometry frame (the frame of `plan`).
    pub odometry: Option<OdometryState>,
    /// The local planner's latest plan (`nav.mode = "planner"`).
    pub plan: Option<PlanView>,
    /// The pose estimate (`scout_types::pose::PoseEstimate` as serde writes it): the track
    /// the GPS navigator steers on, with its 95 % ellipse; `None` before the first trusted fix.
    pub pose: Option<PoseEstimate>,
    /// The power monitor's state (`scout_types::power::PowerState` as serde writes it):
    /// voltage, energy used, Wh/m, level, the reach estimate and the response's note; `None`
    /// before the first sensor frame.
    #[serde(default)]
    pub power: Option<PowerState>,
    pub estop: bool,
    pub mission: MissionState,
    pub health: HealthState,
    /// Changes whenever the live configuration changes; refetch `/api/params` then.
    pub config_rev: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanState {
    /// Robot-frame angle of beam 0, degrees CCW (0 = ahead).
    pub angle_min_deg: f64,
    pub angle_step_deg: f64,
    /// Metres; 0 = no echo. A masked beam keeps what the scanner measured.
    pub ranges_m: Vec<f32>,
    /// Indices of the masked beams (the robot's own mount, `laser.min_range_m` and
    /// `laser.mask`): neither obstacle nor free space; the page draws them in their own colour.
    pub masked: Vec<u16>,
    pub max_range_m: f64,
    pub scan_counter: u16,
    pub age_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AvoidanceState {
    /// Avoidance direction γ, degrees CCW (the red line).
    pub gamma_deg: f64,
    pub speed_mps: f64,
    pub rotate: Option<Turn>,
    pub dto_m: Option<f64>,
}

/// The goal as seen from the robot (the green line).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoalView {
    /// Robot-frame direction, degrees CCW.
    pub relative_deg: f64,
    pub distance_m: f64,
    pub bearing_deg: f64,
    pub waypoint: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GpsState {
    pub lat: f64,
    pub lon: f64,
    pub quality: FixQuality,
    pub trusted: bool,
    pub distrust: Option<String>,
    pub satellites: Option<u8>,
    pub hdop: Option<f64>,
    pub altitude_m: Option<f64>,
    pub course_deg: Option<f64>,
    pub speed_mps: Option<f64>,
    pub age_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurrentsState {
    pub electronics: f64,
    pub motors: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriveState {
    pub linear_mps: f64,
    pub angular_dps: f64,
    pub left_mps: f64,
    pub right_mps: f64,
    pub behaviour: Behaviour,
}

/// A pose in the odometry frame: x forward at start, y left, heading CCW from x.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OdometryState {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_deg: f64,
}

/// The plan as the dashboard draws it; points are `[x, y]` in the odometry frame, m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanView {
    /// `ok`, `no_path` or `no_goal`.
    pub state: String,
    /// Why there is no path (with `no_path`).
    pub reason: Option<String>,
    pub path: Vec<[f64; 2]>,
    pub carrot: Option<[f64; 2]>,
    /// The path's cost in metre-equivalents; `None` without a path.
    pub cost: Option<f64>,
    /// Age of the scan it was planned on, s.
    pub age_s: f64,
}

impl PlanView {
    pub fn new(plan: &Plan, now: Stamp) -> Self {
        let (state, reason) = match &plan.state {
            PlanState::Ok => ("ok", None),
            PlanState::NoPath { reason } => ("no_path", Some(reason.clone())),
            PlanState::NoGoal => ("no_goal", None),
        };
        Self {
            state: state.into(),
            reason,
            path: plan.path.clone(),
            carrot: plan.carrot,
            cost: Some(plan.cost).filter(|c| c.is_finite()),
            age_s: age(now, plan.stamp),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionState {
    /// `[lat, lon]` pairs.
    pub waypoints: Vec<[f64; 2]>,
    pub revision: u64,
    /// Index of the active waypoint, when the navigator says.
    pub active: Option<usize>,
    /// Each waypoint's radius, speed limit and pause (a mission file's), by index.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub options: Vec<WaypointOptions>,
    /// How far along the mission is, while a waypoint is sought or paused at.
    #[serde(default)]
    pub progress: Option<ProgressView>,
}

/// The mission's progress (the dashboard's mission panel, Foxglove's `/scout/state`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProgressView {
    /// The leg being driven, 1-based (leg 1 ends at waypoint 0), of `legs`.
    pub leg: usize,
    pub legs: usize,
    /// Along the route to its end, m.
    pub remaining_m: Option<f64>,
    /// `remaining_m` at the leg's speed limit or `speed.v_max_mps`, plus the pauses still
    /// ahead, s.
    pub eta_s: Option<f64>,
    /// Distance from the leg's line, m, positive right (`mission.track = "line"`).
    pub xtrack_m: Option<f64>,
    /// Farther from the line than `mission.max_xtrack_m`.
    pub off_track: bool,
    /// The active waypoint's speed limit, m/s.
    pub speed_limit_mps: Option<f64>,
    /// Seconds of pause left at the waypoint reached (`paused`).
    pub pause_left_s: Option<f64>,
}

impl ProgressView {
    /// The progress `state` says of `mission`, with the config's speed for the estimate.
    pub fn of(state: &GoalState, mission: &Mission, config: &Config) -> Option<Self> {
        let legs = mission.waypoints.len();
        let pauses_after = |i: usize| -> f64 {
            (i..legs)
                .filter_map(|k| mission.options(k).pause_s)
                .sum::<f64>()
        };
        match state {
            GoalState::Seeking { waypoint, leg, .. } => {
                let v = leg
                    .speed_limit_mps
                    .map_or(config.speed.v_max_mps, |l| l.min(config.speed.v_max_mps));
                let eta = (v > 0.0).then(|| leg.remaining_m / v + pauses_after(*waypoint));
                Some(Self {
                    leg: waypoint + 1,
                    legs,
                    remaining_m: Some(leg.remaining_m),
                    eta_s: eta,
                    xtrack_m: leg.xtrack_m,
                    off_track: leg
                        .xtrack_m
                        .is_some_and(|x| x.abs() > config.mission.max_xtrack_m),
                    speed_limit_mps: leg.speed_limit_mps,
                    pause_left_s: None,
                })
            }
            GoalState::Paused { waypoint, left_s } => Some(Self {
                leg: waypoint + 1,
                legs,
                remaining_m: None,
                eta_s: None,
                xtrack_m: None,
                off_track: false,
                speed_limit_mps: None,
                pause_left_s: Some(*left_s),
            }),
            GoalState::NoFix { waypoint } => Some(Self {
                leg: waypoint + 1,
                legs,
                remaining_m: None,
                eta_s: None,
                xtrack_m: None,
                off_track: false,
                speed_limit_mps: mission.options(*waypoint).speed_mps,
                pause_left_s: None,
            }),
            GoalState::Idle | GoalState::Reached => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HealthState {
    pub laser: LaserHealth,
    pub link: LinkHealth,
    pub gps: GpsHealth,
    pub telemetry: TelemetryHealth,
    /// The pose estimator's counts: inputs used, left out by the innovation gate, resets,
    /// too late, refused. `None` before the estimator has started.
    pub pose: Option<PoseCounters>,
    /// The stall detector: stalls counted, the last one's time and place, a mission they
    /// ended (docs/stall.md).
    #[serde(default)]
    pub stall: scout_types::StallStatus,
}

fn age(now: Stamp, then: Stamp) -> f64 {
    now.saturating_duration_since(then).as_secs_f64()
}

impl StateMessage {
    /// The state message for `snap` at `now`.
    pub fn build(snap: &BusSnapshot, seq: u64, config_rev: u64, now: Stamp) -> Self {
        let gps_params = &snap.config.gps;
        let heading_magnetic_deg = snap
            .sensors
            .and_then(|s| s.heading)
            .map(|h| h.magnetic_deg)
            .filter(|h| h.is_finite());
        // The declination the navigator applies: configured, or the receiver's variation.
        let declination =
            gps_params.declination(snap.fix.as_ref().and_then(|f| f.magnetic_variation_deg));
        let heading_deg = heading_magnetic_deg
            .map(|m| true_heading_deg(m, declination, gps_params.mount_offset_deg));
        let north_deg = heading_deg.map(|h| bearing_to_robot_rad(0.0, h).to_degrees());
        let scan = snap.scan.as_ref().map(|s| ScanState {
            angle_min_deg: s.angle_min.deg(),
            angle_step_deg: s.angle_step.deg(),
            ranges_m: s.ranges_m.clone(),
            masked: (0..s.ranges_m.len())
                .filter(|&i| s.is_masked(i))
                .filter_map(|i| u16::try_from(i).ok())
                .collect(),
            max_range_m: s.max_range.0,
            scan_counter: s.device.scan_counter,
            age_s: age(now, s.stamp),
        });
        let avoidance = snap.avoidance.map(|a| AvoidanceState {
            gamma_deg: a.gamma.deg(),
            speed_mps: a.speed.0,
            rotate: a.rotate,
            dto_m: a.dto.map(|d| d.0),
        });
        let progress = ProgressView::of(&snap.goal.state, &snap.mission, &snap.config);
        let (goal, goal_state, active) = match &snap.goal.state {
            GoalState::Idle => (None, "idle", None),
            GoalState::NoFix { waypoint } => (None, "no_fix", Some(*waypoint)),
            GoalState::Paused { waypoint, .. } => (None, "paused", Some(*waypoint)),
            GoalState::Seeking {
                waypoint,
                relative,
                bearing_deg,
                distance,
                ..
            } => (
                Some(GoalView {
                    relative_deg: relative.deg(),
                    distance_m: distance.0,
                    bearing_deg: *bearing_deg,
                    waypoint: *waypoint,
                }),
                "seeking",
                Some(*waypoint),
            ),
            GoalState::Reached => (None, "reached", None),
        };
        let gps = snap.fix.as_ref().and_then(|f| {
            f.position.map(|p| GpsState {
                lat: p.lat_deg,
                lon: p.lon_deg,
                quality: f.quality,
                trusted: f.trusted,
                distrust: f.distrust.clone(),
                satellites: f.satellites,
                hdop: f.hdop,
                altitude_m: f.altitude.map(|a| a.0),
                course_deg: f.course_deg,
                speed_mps: f.speed.map(|s| s.0),
                age_s: age(now, f.stamp),
            })
        });
        let ultrasonic = snap
            .sensors
            .map(|s| s.ultrasonic.ranges.map(|r| r.map(|m| m.0)))
            .unwrap_or([None; 3]);
        let d = &snap.drive;
        Self {
            kind: "state".into(),
            schema: SCHEMA_VERSION,
            seq,
            scan,
            avoidance,
            goal,
            goal_state: goal_state.into(),
            heading_deg,
            heading_magnetic_deg,
            north_deg,
            gps,
            ultrasonic_m: ultrasonic,
            ultrasonic_axes_deg: Ultrasonic::AXES_DEG,
            currents_a: snap.sensors.map(|s| CurrentsState {
                electronics: s.currents.electronics.0,
                motors: s.currents.motors.0,
            }),
            battery_v: snap.sensors.map(|s| s.battery.0),
            sensors_age_s: snap.sensors.map(|s| age(now, s.stamp)),
            drive: DriveState {
                linear_mps: d.linear.0,
                angular_dps: d.angular.0.to_degrees(),
                left_mps: d.left.0,
                right_mps: d.right.0,
                behaviour: d.behaviour,
            },
            behaviour: snap.trace.behaviour,
            reason: snap.trace.reason.clone(),
            odometry: snap.odometry.map(|d| OdometryState {
                x_m: d.pose.x,
                y_m: d.pose.y,
                theta_deg: d.pose.theta.to_degrees(),
            }),
            plan: snap.plan.as_ref().map(|p| PlanView::new(p, now)),
            pose: snap.pose.clone(),
            power: snap.power.clone(),
            estop: snap.estop.engaged,
            mission: MissionState {
                waypoints: snap
                    .mission
                    .waypoints
                    .iter()
                    .map(|p| [p.lat_deg, p.lon_deg])
                    .collect(),
                revision: snap.mission.revision,
                active,
                options: snap.mission.options.clone(),
                progress,
            },
            health: HealthState {
                laser: snap.laser_health.clone(),
                link: snap.link_health.clone(),
                gps: snap.gps_health.clone(),
                telemetry: snap.telemetry_health.clone(),
                pose: snap.pose.as_ref().map(|p| p.counters),
                stall: snap.stall.clone(),
            },
            config_rev,
        }
    }
}

/// Where the robot has been: positions of fixes, thinned to one every `min_step_m`, at most
/// `capacity` (the oldest go first).
#[derive(Debug, Clone)]
pub struct Track {
    points: VecDeque<TrackPoint>,
    capacity: usize,
    min_step_m: f64,
}

/// One point of the track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackPoint {
    pub lat: f64,
    pub lon: f64,
    pub trusted: bool,
}

impl Default for Track {
    fn default() -> Self {
        Self::new(5000, 0.3)
    }
}

impl Track {
    pub fn new(capacity: usize, min_step_m: f64) -> Self {
        Self {
            points: VecDeque::new(),
            capacity: capacity.max(1),
            min_step_m,
        }
    }

    /// Adds the position of `fix` if it moved far enough from the last point; returns whether
    /// it was added.
    pub fn push(&mut self, fix: &GpsFix) -> bool {
        fix.position
            .is_some_and(|p| self.push_position(p, fix.trusted))
    }

    /// Adds a position (`trusted`: from a trusted fix, or a pose estimate) if it is valid and
    /// moved far enough from the last point; returns whether it was added.
    pub fn push_position(&mut self, p: GeoPoint, trusted: bool) -> bool {
        let Some(p) = GeoPoint::new(p.lat_deg, p.lon_deg) else {
            return false;
        };
        if let Some(last) = self.points.back()
            && approx_distance_m(last.lat, last.lon, p.lat_deg, p.lon_deg) < self.min_step_m
        {
            return false;
        }
        if self.points.len() == self.capacity {
            self.points.pop_front();
        }
        self.points.push_back(TrackPoint {
            lat: p.lat_deg,
            lon: p.lon_deg,
            trusted,
        });
        true
    }

    pub fn points(&self) -> impl Iterator<Item = &TrackPoint> {
        self.points.iter()
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Equirectangular distance: plenty for thinning a track (metres apart, not kilometres).
fn approx_distance_m(lat1: f64, lon1: f64, lat2: f64, lon2: f64) -> f64 {
    const R: f64 = 6_371_008.8;
    let x = (lon2 - lon1).to_radians() * ((lat1 + lat2) / 2.0).to_radians().cos();
    let y = (lat2 - lat1).to_radians();
    R * x.hypot(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use scout_types::{
        Amperes, Currents, Heading, Meters, Radians, ScanDeviceInfo, Stamp, Volts, bus,
    };

    fn sensors(now: Stamp) -> Sensors {
        Sensors {
            stamp: now,
            seq: 1,
            board_time_ms: 10,
            heading: Some(Heading { magnetic_deg: 88.0 }),
            ultrasonic: Ultrasonic {
                ranges: [Some(Meters(1.0)), None, Some(Meters(0.5))],
            },
            currents: Currents {
                electronics: Amperes(0.8),
                motors: Amperes(2.5),
            },
            battery: Volts(12.4),
        }
    }

    #[tokio::test(start_paused = true)]
    async fn the_scan_names_its_masked_beams() {
        let now = Stamp::now();
        let (bus, _controls, senders) = bus::channels(Config::default(), now);
        let mut scan = Scan {
            stamp: now,
            angle_min: Radians::from_deg(-135.0),
            angle_step: Radians::from_deg(1.0),
            ranges_m: vec![0.15; 271],
            masked: Vec::new(),
            max_range: Meters(4.0),
            device: ScanDeviceInfo::default(),
        };
        scan.set_masked(|i| i <= 1 || (240..=243).contains(&i));
        senders.scan.send_replace(Some(Arc::new(scan)));
        let msg = StateMessage::build(&BusSnapshot::take(&bus), 1, 0, now);
        let v = serde_json::to_value(&msg).unwrap();
        assert_eq!(
            v["scan"]["masked"],
            serde_json::json!([0, 1, 240, 241, 242, 243])
        );
        assert_eq!(
            v["scan"]["ranges_m"][0],
            f64::from(0.15f32),
            "the raw range is kept"
        );
    }

    #[tokio::test(start_paused = true)]
    async fn state_carries_the_battery_level_and_the_reach() {
        use scout_types::power::{PowerLevel, PowerState, Reach};
        let now = Stamp::now();
        let (bus, _controls, senders) = bus::channels(Config::default(), now);
        let v =
            serde_json::to_value(StateMessage::build(&BusSnapshot::take(&bus), 1, 0, now)).unwrap();
        assert!(v["power"].is_null(), "{v}");
        senders.power.send_replace(Some(PowerState {
            stamp: now,
            volts: 12.5,
            resting_volts: 12.7,
            amps: 4.0,
            energy_wh: 60.0,
            usable_wh: 115.0,
            wh_per_m: 0.02,
            learned_m: 300.0,
            level: PowerLevel::Return,
            reason: "return: 52 % used".into(),
            reach: Some(Reach {
                waypoint: 2,
                to_waypoint_m: 100.0,
                back_m: 400.0,
                needed_wh: 12.0,
                available_wh: 43.5,
                ok: true,
            }),
            returning: true,
            note: Some("returning".into()),
            refused: 0,
        }));
        let v =
            serde_json::to_value(StateMessage::build(&BusSnapshot::take(&bus), 2, 0, now)).unwrap();
        assert_eq!(v["power"]["level"], "return");
        assert_eq!(v["power"]["energy_wh"], 60.0);
        assert_eq!(v["power"]["reach"]["waypoint"], 2);
        assert_eq!(v["power"]["reach"]["ok"], true);
        assert_eq!(v["power"]["returning"], true);
        let back: StateMessage = serde_json::from_value(v).unwrap();
        assert_eq!(back.power.unwrap().level, PowerLevel::Return);
    }

    #[tokio::test(start_paused = true)]
    async fn state_carries_the_pose_estimate_and_its_gate_counts() {
        use scout_types::pose::{CHI2_2D_95, Learned};
        let now = Stamp::now();
        let (bus, _controls, senders) = bus::channels(Config::default(), now);
        let v =
            serde_json::to_value(StateMessage::build(&BusSnapshot::take(&bus), 1, 0, now)).unwrap();
        assert!(v["pose"].is_null() && v["health"]["pose"].is_null(), "{v}");
        let p = scout_types::GeoPoint {
            lat_deg: 51.0,
            lon_deg: 7.0,
        };
        let cov = [[0.04, 0.0], [0.0, 0.09]];
        senders.pose.send_replace(Some(PoseEstimate {
            velocity_mps: [0.5, 0.0],
            learned: Learned {
                speed_slip: 0.95,
                turn_slip: 0.7,
                compass_offset_deg: -2.0,
                compass_per_amp_deg: 0.5,
            },
            counters: PoseCounters {
                gps_used: 40,
                gps_gated: 3,
                compass_gated: 1,
                ..PoseCounters::default()
            },
            ..PoseEstimate::standing(now, p, 90.0, cov)
        }));

        let v =
            serde_json::to_value(StateMessage::build(&BusSnapshot::take(&bus), 2, 0, now)).unwrap();
        assert_eq!(v["pose"]["heading_deg"], 90.0);
        assert!(
            (v["pose"]["ellipse"]["semi_major_m"].as_f64().unwrap() - 0.3 * CHI2_2D_95.sqrt())
                .abs()
                < 1e-9
        );
        assert_eq!(v["health"]["pose"]["gps_gated"], 3);
        assert_eq!(v["health"]["pose"]["compass_gated"], 1);
    }

    #[tokio::test(start_paused = true)]
    async fn state_carries_the_issue_fields_with_their_names() {
        let now = Stamp::now();
        let (bus, _controls, senders) = bus::channels(Config::default(), now);
        senders.scan.send_replace(Some(Arc::new(Scan {
            stamp: now,
            angle_min: Radians::from_deg(-135.0),
            angle_step: Radians::from_deg(1.0),
            ranges_m: vec![1.5; 271],
            masked: Vec::new(),
            max_range: Meters(4.0),
            device: ScanDeviceInfo::default(),
        })));
        senders.sensors.send_replace(Some(sensors(now)));
        senders.goal.send_replace(GoalDirection {
            stamp: now,
            state: GoalState::Seeking {
                waypoint: 0,
                relative: Radians::from_deg(30.0),
                bearing_deg: 60.0,
                distance: Meters(12.0),
                leg: Default::default(),
            },
        });
        let snap = BusSnapshot::take(&bus);
        let msg = StateMessage::build(&snap, 7, 0, now);
        let v = serde_json::to_value(&msg).unwrap();
        assert_eq!(v["type"], "state");
        assert_eq!(v["schema"], SCHEMA_VERSION);
        assert_eq!(v["scan"]["ranges_m"].as_array().unwrap().len(), 271);
        assert_eq!(v["scan"]["masked"], serde_json::json!([]));
        assert!((v["scan"]["angle_min_deg"].as_f64().unwrap() + 135.0).abs() < 1e-9);
        assert!((v["goal"]["relative_deg"].as_f64().unwrap() - 30.0).abs() < 1e-9);
        assert_eq!(v["goal"]["distance_m"], 12.0);
        // Default declination 0: true heading = magnetic; north is 88° to the left.
        assert_eq!(v["heading_deg"], 88.0);
        assert!((v["north_deg"].as_f64().unwrap() - 88.0).abs() < 1e-9);
        assert_eq!(v["ultrasonic_m"], serde_json::json!([1.0, null, 0.5]));
        assert_eq!(v["currents_a"]["motors"], 2.5);
        assert_eq!(v["behaviour"], "idle");
        assert!(v["gps"].is_null());
        assert!(v["avoidance"].is_null());
        assert!(v["plan"].is_null());
        assert!(v["odometry"].is_null());
        // It reads back as the same struct.
        let back: StateMessage = serde_json::from_value(v).unwrap();
        assert_eq!(back, msg);
    }

    #[tokio::test(start_paused = true)]
    async fn state_carries_the_plan_and_the_pose_of_its_frame() {
        use scout_types::plan::OdomPose;
        let now = Stamp::now();
        let (bus, _controls, senders) = bus::channels(Config::default(), now);
        senders.odometry.send_replace(Some(DeadReckoning {
            stamp: now,
            pose: OdomPose {
                x: 1.0,
                y: 2.0,
                theta: std::f64::consts::FRAC_PI_2,
            },
            at_scan: None,
            goal: Some([5.0, 2.0]),
            stall: None,
            line: None,
        }));
        senders.plan.send_replace(Some(Arc::new(Plan {
            stamp: now,
            state: PlanState::Ok,
            path: vec![[1.0, 2.0], [1.0, 2.5], [1.5, 3.0]],
            carrot: Some([1.0, 2.5]),
            cost: 1.3,
        })));
        let v =
            serde_json::to_value(StateMessage::build(&BusSnapshot::take(&bus), 1, 0, now)).unwrap();
        assert_eq!(v["plan"]["state"], "ok");
        assert!(v["plan"]["reason"].is_null());
        assert_eq!(v["plan"]["path"].as_array().unwrap().len(), 3);
        assert_eq!(v["plan"]["carrot"], serde_json::json!([1.0, 2.5]));
        assert_eq!(v["plan"]["cost"], 1.3);
        assert_eq!(v["odometry"]["x_m"], 1.0);
        assert!((v["odometry"]["theta_deg"].as_f64().unwrap() - 90.0).abs() < 1e-9);

        senders.plan.send_replace(Some(Arc::new(Plan::without_path(
            now,
            PlanState::NoPath {
                reason: "enclosed".into(),
            },
        ))));
        let v =
            serde_json::to_value(StateMessage::build(&BusSnapshot::take(&bus), 2, 0, now)).unwrap();
        assert_eq!(v["plan"]["state"], "no_path");
        assert_eq!(v["plan"]["reason"], "enclosed");
        assert!(v["plan"]["cost"].is_null(), "an infinite cost is absent");
        assert!(v["plan"]["carrot"].is_null());
    }

    #[test]
    fn track_thins_and_is_bounded() {
        let mut t = Track::new(3, 1.0);
        let fix = |lat: f64| GpsFix {
            stamp: Stamp::now(),
            utc_time_s: None,
            position: Some(GeoPoint {
                lat_deg: lat,
                lon_deg: 11.0,
            }),
            altitude: None,
            quality: FixQuality::Gps,
            satellites: None,
            hdop: None,
            course_deg: None,
            speed: None,
            true_heading_deg: None,
            magnetic_variation_deg: None,
            trusted: true,
            distrust: None,
        };
        assert!(t.push(&fix(48.0)));
        assert!(!t.push(&fix(48.000001))); // 0.11 m
        for i in 1..=4 {
            assert!(t.push(&fix(48.0 + f64::from(i) * 1e-4))); // 11 m apart
        }
        assert_eq!(t.len(), 3);
        assert!((t.points().next().unwrap().lat - 48.0002).abs() < 1e-9);
    }
}
