//! The Foxglove adapter: every topic Scout logs on its foxglove [`Context`] (which fans out to
//! the Foxglove WebSocket server and the MCAP recorder), the services and the parameters.
//!
//! Topics (see `docs/telemetry.md`):
//! - well-known schemas for the viewers: `/scan` (`LaserScan`, frame `laser`), `/gps` and
//!   `/goal_fix` (`LocationFix`, Map panel), `/pose` (`LocationFix`, Map panel: the pose
//!   estimate with its covariance, beside the raw `/gps`), `/tf` (`FrameTransforms`, `base_link→laser`
//!   and `odom→base_link`), `/markers` (`SceneUpdate`: the red/blue/green direction arrows),
//!   `/map` (`Grid`, frame `odom`: the planner's map), `/plan/markers` (`SceneUpdate`, frame
//!   `odom`: the planned path and its carrot), `/log` (`Log`);
//! - JSON for plots: `/steering`, `/ultrasonic`, `/currents`;
//! - JSON of Scout's own messages, exactly as `scout_types` serialises them, so a replay reads
//!   them back with `serde_json`: `/laser/scan`, `/sensors`, `/gps/fix`, `/nmea`, `/goal`,
//!   `/avoidance`, `/decision`, `/drive`, `/plan`, `/mission`, `/mission/progress`, `/estop`,
//!   `/power` (the power monitor's `scout_types::power::PowerState`), `/pose/estimate`.
//!
//! Frames: `odom` is the odometry frame the arbiter dead-reckons and the planner maps in;
//! `base_link` is the robot, placed in `odom` by each dead-reckoned pose; `laser` sits at
//! `base_link`'s origin. The map and the path are drawn where the robot thinks they are, so
//! they stay put in `odom` while the robot moves over them.
//!
//! Services `/set_goal`, `/set_waypoints`, `/estop`, `/resume` (JSON) and the Parameters
//! capability go through the same [`Commander`] as the web page.

use crate::command::{Command, Commander, LogEvent, LogLevel};
use foxglove::messages::packed_element_field::NumericType;
use foxglove::messages::{
    ArrowPrimitive, Color, FrameTransform, FrameTransforms, Grid, LaserScan, LinePrimitive,
    LocationFix, Log, PackedElementField, Point3, Pose, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, Timestamp, Vector2, Vector3,
};
use foxglove::websocket::service::{Service, ServiceSchema};
use foxglove::websocket::{
    AnyClient, GetParametersResponder, Parameter, ParameterHandler, ParameterValue,
    SetParametersResponder,
};
use foxglove::{Channel, Context, FoxgloveError, PartialMetadata, RawChannel, Schema};
use scout_types::angle::{bearing_to_robot_rad, true_heading_deg};
use scout_types::config::{Config, specs};
use scout_types::plan::{MapImage, OdomPose, Plan};
use scout_types::pose::PoseEstimate;
use scout_types::{GoalState, GpsFix, Scan, Sensors, Stamp};
use serde::Serialize;
use serde_json::{Value, json};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Nanoseconds since the Unix epoch at which a value stamped `stamp` was measured.
pub fn unix_nanos(stamp: Stamp, now: Stamp) -> u64 {
    let wall = SystemTime::now()
        .checked_sub(now.saturating_duration_since(stamp))
        .unwrap_or_else(SystemTime::now);
    wall.duration_since(UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

fn timestamp(ns: u64) -> Timestamp {
    let d = Duration::from_nanos(ns);
    Timestamp::new(
        u32::try_from(d.as_secs()).unwrap_or(u32::MAX),
        d.subsec_nanos(),
    )
}

/// A JSON topic with a (descriptive) JSON schema.
#[derive(Debug)]
pub struct JsonTopic {
    raw: Arc<RawChannel>,
}

impl JsonTopic {
    fn new(
        ctx: &Arc<Context>,
        topic: &str,
        schema_name: &str,
        schema: Value,
    ) -> Result<Self, FoxgloveError> {
        let schema = Schema::new(schema_name, "jsonschema", schema.to_string().into_bytes());
        let raw = ctx
            .channel_builder(topic)
            .message_encoding("json")
            .schema(schema)
            .build_raw()?;
        Ok(Self { raw })
    }

    /// Logs `value` with log time `ns` (only when some sink listens).
    pub fn log<T: Serialize + ?Sized>(&self, value: &T, ns: u64) {
        if !self.raw.has_sinks() {
            return;
        }
        if let Ok(bytes) = serde_json::to_vec(value) {
            self.raw
                .log_with_meta(&bytes, PartialMetadata::with_log_time(ns));
        }
    }
}

fn object_schema(title: &str, properties: Value) -> Value {
    json!({"type": "object", "title": title, "properties": properties})
}

fn opaque(title: &str) -> Value {
    json!({"type": "object", "title": title, "description": "serde JSON of scout_types; see docs/telemetry.md"})
}

/// Every topic Scout logs.
#[derive(Debug)]
pub struct Topics {
    pub scan: Channel<LaserScan>,
    pub gps: Channel<LocationFix>,
    pub goal_fix: Channel<LocationFix>,
    /// The pose estimate for the Map panel, at each fix.
    pub pose_fix: Channel<LocationFix>,
    pub tf: Channel<FrameTransforms>,
    pub markers: Channel<SceneUpdate>,
    pub map: Channel<Grid>,
    pub plan_markers: Channel<SceneUpdate>,
    pub log: Channel<Log>,
    pub steering: JsonTopic,
    pub ultrasonic: JsonTopic,
    pub currents: JsonTopic,
    pub raw_scan: JsonTopic,
    pub sensors: JsonTopic,
    pub fix: JsonTopic,
    pub nmea: JsonTopic,
    pub goal: JsonTopic,
    pub avoidance: JsonTopic,
    pub decision: JsonTopic,
    pub drive: JsonTopic,
    pub plan: JsonTopic,
    pub mission: JsonTopic,
    /// The mission's progress (leg, route left, time left, cross-track error).
    pub progress: JsonTopic,
    pub estop: JsonTopic,
    /// The power monitor's state (battery, energy, Wh/m, level, reach).
    pub power: JsonTopic,
    /// The pose estimate as `scout_types::pose::PoseEstimate`, at each fix.
    pub pose: JsonTopic,
}

/// The topic names, for tests and the layout.
pub const TOPIC_NAMES: &[&str] = &[
    "/scan",
    "/gps",
    "/goal_fix",
    "/pose",
    "/tf",
    "/markers",
    "/map",
    "/plan/markers",
    "/log",
    "/steering",
    "/ultrasonic",
    "/currents",
    "/laser/scan",
    "/sensors",
    "/gps/fix",
    "/nmea",
    "/goal",
    "/avoidance",
    "/decision",
    "/drive",
    "/plan",
    "/mission",
    "/mission/progress",
    "/estop",
    "/power",
    "/pose/estimate",
];

impl Topics {
    pub fn new(ctx: &Arc<Context>) -> Result<Self, FoxgloveError> {
        let num = json!({"type": ["number", "null"]});
        Ok(Self {
            scan: ctx.channel_builder("/scan").build(),
            gps: ctx.channel_builder("/gps").build(),
            goal_fix: ctx.channel_builder("/goal_fix").build(),
            pose_fix: ctx.channel_builder("/pose").build(),
            tf: ctx.channel_builder("/tf").build(),
            markers: ctx.channel_builder("/markers").build(),
            map: ctx.channel_builder("/map").build(),
            plan_markers: ctx.channel_builder("/plan/markers").build(),
            log: ctx.channel_builder("/log").build(),
            steering: JsonTopic::new(
                ctx,
                "/steering",
                "scout.Steering",
                object_schema(
                    "robot-frame directions, degrees CCW",
                    json!({"avoidance_deg": num, "north_deg": num, "goal_deg": num, "speed_mps": num}),
                ),
            )?,
            ultrasonic: JsonTopic::new(
                ctx,
                "/ultrasonic",
                "scout.Ultrasonic",
                object_schema(
                    "ultrasonic ranges, m (null = no echo)",
                    json!({"left_m": num, "centre_m": num, "right_m": num}),
                ),
            )?,
            currents: JsonTopic::new(
                ctx,
                "/currents",
                "scout.Currents",
                object_schema(
                    "currents, A; battery, V",
                    json!({"electronics_a": num, "motors_a": num, "battery_v": num}),
                ),
            )?,
            raw_scan: JsonTopic::new(
                ctx,
                "/laser/scan",
                "scout.Scan",
                opaque("scout_types::Scan"),
            )?,
            sensors: JsonTopic::new(
                ctx,
                "/sensors",
                "scout.Sensors",
                opaque("scout_types::Sensors"),
            )?,
            fix: JsonTopic::new(
                ctx,
                "/gps/fix",
                "scout.GpsFix",
                opaque("scout_types::GpsFix"),
            )?,
            nmea: JsonTopic::new(
                ctx,
                "/nmea",
                "scout.Nmea",
                object_schema("one NMEA sentence", json!({"sentence": {"type": "string"}})),
            )?,
            goal: JsonTopic::new(
                ctx,
                "/goal",
                "scout.GoalDirection",
                opaque("scout_types::GoalDirection"),
            )?,
            avoidance: JsonTopic::new(
                ctx,
                "/avoidance",
                "scout.Avoidance",
                opaque("scout_types::Avoidance"),
            )?,
            decision: JsonTopic::new(
                ctx,
                "/decision",
                "scout.DecisionTrace",
                opaque("scout_types::DecisionTrace"),
            )?,
            drive: JsonTopic::new(
                ctx,
                "/drive",
                "scout.DriveCommand",
                opaque("scout_types::DriveCommand"),
            )?,
            plan: JsonTopic::new(
                ctx,
                "/plan",
                "scout.Plan",
                opaque("scout_types::plan::Plan"),
            )?,
            mission: JsonTopic::new(
                ctx,
                "/mission",
                "scout.Mission",
                opaque("scout_types::Mission"),
            )?,
            progress: JsonTopic::new(
                ctx,
                "/mission/progress",
                "scout.MissionProgress",
                opaque("scout_telemetry::state::ProgressView"),
            )?,
            estop: JsonTopic::new(ctx, "/estop", "scout.EStop", opaque("scout_types::EStop"))?,
            power: JsonTopic::new(
                ctx,
                "/power",
                "scout.PowerState",
                opaque("scout_types::power::PowerState"),
            )?,
            pose: JsonTopic::new(
                ctx,
                "/pose/estimate",
                "scout.PoseEstimate",
                opaque("scout_types::pose::PoseEstimate"),
            )?,
        })
    }

    /// A scan: `/scan` for the viewers, `/laser/scan` raw.
    pub fn log_scan(&self, scan: &Scan, ns: u64) {
        if self.scan.has_sinks() {
            self.scan
                .log_with_meta(&laser_scan(scan, ns), PartialMetadata::with_log_time(ns));
        }
        self.raw_scan.log(scan, ns);
    }

    /// A sensor frame: `/sensors` raw, `/ultrasonic` and `/currents` for plots.
    pub fn log_sensors(&self, s: &Sensors, ns: u64) {
        self.sensors.log(s, ns);
        let [l, c, r] = s.ultrasonic.ranges.map(|m| m.map(|m| m.0));
        self.ultrasonic
            .log(&json!({"left_m": l, "centre_m": c, "right_m": r}), ns);
        self.currents.log(
            &json!({"electronics_a": s.currents.electronics.0, "motors_a": s.currents.motors.0, "battery_v": s.battery.0}),
            ns,
        );
    }

    /// A fix: `/gps/fix` raw, `/gps` for the Map panel (when it has a position).
    pub fn log_fix(&self, fix: &GpsFix, heading_deg: Option<f64>, ns: u64) {
        self.fix.log(fix, ns);
        if let Some(p) = fix.position {
            let colour = if fix.trusted {
                (0.1, 0.6, 1.0)
            } else {
                (1.0, 0.5, 0.1)
            };
            let msg = LocationFix {
                timestamp: Some(timestamp(ns)),
                frame_id: "gps".into(),
                latitude: p.lat_deg,
                longitude: p.lon_deg,
                altitude: fix.altitude.map(|a| a.0).unwrap_or(0.0),
                position_covariance: hdop_covariance(fix.hdop),
                position_covariance_type: if fix.hdop.is_some() { 1 } else { 0 },
                heading: heading_deg,
                color: Some(Color {
                    r: colour.0,
                    g: colour.1,
                    b: colour.2,
                    a: 1.0,
                }),
                ..Default::default()
            };
            self.gps
                .log_with_meta(&msg, PartialMetadata::with_log_time(ns));
        }
    }

    /// The pose estimate: `/pose/estimate` as Scout writes it, `/pose` for the Map panel.
    pub fn log_pose(&self, e: &PoseEstimate, ns: u64) {
        self.pose.log(e, ns);
        self.pose_fix.log_with_meta(
            &pose_location_fix(e, ns),
            PartialMetadata::with_log_time(ns),
        );
    }

    /// The active goal on the map.
    pub fn log_goal_fix(&self, lat: f64, lon: f64, ns: u64) {
        let msg = LocationFix {
            timestamp: Some(timestamp(ns)),
            frame_id: "goal".into(),
            latitude: lat,
            longitude: lon,
            color: Some(Color {
                r: 0.1,
                g: 0.8,
                b: 0.2,
                a: 1.0,
            }),
            ..Default::default()
        };
        self.goal_fix
            .log_with_meta(&msg, PartialMetadata::with_log_time(ns));
    }

    /// The directions of the seed's GUI: `/steering` and `/markers`.
    pub fn log_directions(&self, d: &Directions, ns: u64) {
        self.steering.log(
            &json!({"avoidance_deg": d.avoidance_deg, "north_deg": d.north_deg, "goal_deg": d.goal_deg, "speed_mps": d.speed_mps}),
            ns,
        );
        if self.markers.has_sinks() {
            self.markers
                .log_with_meta(&markers(d, ns), PartialMetadata::with_log_time(ns));
        }
    }

    /// `base_link → laser` (the scanner sits at the robot's origin in Scout's frame).
    pub fn log_tf(&self, ns: u64) {
        let msg = FrameTransforms {
            transforms: vec![FrameTransform {
                timestamp: Some(timestamp(ns)),
                parent_frame_id: "base_link".into(),
                child_frame_id: "laser".into(),
                translation: Some(Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                }),
                rotation: Some(Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                }),
            }],
        };
        self.tf
            .log_with_meta(&msg, PartialMetadata::with_log_time(ns));
    }

    /// `odom → base_link`: where the robot is in the frame of the map and the path.
    pub fn log_odometry(&self, pose: &OdomPose, ns: u64) {
        if !self.tf.has_sinks() {
            return;
        }
        let half = pose.theta / 2.0;
        let msg = FrameTransforms {
            transforms: vec![FrameTransform {
                timestamp: Some(timestamp(ns)),
                parent_frame_id: "odom".into(),
                child_frame_id: "base_link".into(),
                translation: Some(Vector3 {
                    x: pose.x,
                    y: pose.y,
                    z: 0.0,
                }),
                rotation: Some(Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: half.sin(),
                    w: half.cos(),
                }),
            }],
        };
        self.tf
            .log_with_meta(&msg, PartialMetadata::with_log_time(ns));
    }

    /// A plan: `/plan` raw, `/plan/markers` for the 3D panel.
    pub fn log_plan(&self, plan: &Plan, ns: u64) {
        self.plan.log(plan, ns);
        if self.plan_markers.has_sinks() {
            self.plan_markers
                .log_with_meta(&plan_scene(plan, ns), PartialMetadata::with_log_time(ns));
        }
    }

    /// The planner's map on `/map`.
    pub fn log_map(&self, image: &MapImage, ns: u64) {
        if !self.map.has_sinks() {
            return;
        }
        if let Some(grid) = map_grid(image, ns) {
            self.map
                .log_with_meta(&grid, PartialMetadata::with_log_time(ns));
        }
    }

    pub fn log_event(&self, e: &LogEvent, ns: u64) {
        let level = match e.level {
            LogLevel::Info => 2,
            LogLevel::Warning => 3,
            LogLevel::Error => 4,
        };
        let msg = Log {
            timestamp: Some(timestamp(ns)),
            level,
            message: e.message.clone(),
            name: "scout".into(),
            file: String::new(),
            line: 0,
        };
        self.log
            .log_with_meta(&msg, PartialMetadata::with_log_time(ns));
    }
}

/// The three directions of the seed's GUI, robot frame, degrees CCW.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Directions {
    pub avoidance_deg: Option<f64>,
    pub north_deg: Option<f64>,
    pub goal_deg: Option<f64>,
    pub speed_mps: Option<f64>,
}

impl Directions {
    /// `receiver_variation_deg`: the magnetic variation of the latest fix, which applies
    /// as the navigator applies it (`GpsParams::declination`).
    pub fn new(
        avoidance: Option<&scout_types::Avoidance>,
        sensors: Option<&Sensors>,
        goal: &GoalState,
        config: &Config,
        receiver_variation_deg: Option<f64>,
    ) -> Self {
        let declination = config.gps.declination(receiver_variation_deg);
        let heading = sensors
            .and_then(|s| s.heading)
            .map(|h| true_heading_deg(h.magnetic_deg, declination, config.gps.mount_offset_deg));
        Self {
            avoidance_deg: avoidance.map(|a| a.gamma.deg()),
            north_deg: heading.map(|h| bearing_to_robot_rad(0.0, h).to_degrees()),
            goal_deg: match goal {
                GoalState::Seeking { relative, .. } => Some(relative.deg()),
                _ => None,
            },
            speed_mps: avoidance.map(|a| a.speed.0),
        }
    }
}

/// The pose estimate as a `LocationFix`: its position, its true heading, and its position
/// covariance, which the Map panel draws as the uncertainty around it. `LocationFix` wants
/// the covariance in ENU, row-major 3×3; the estimate's is the 2×2 east-north block, and
/// the estimator knows nothing of height, so the up variance is left 0 and its
/// covariance type is "known" (3) for the horizontal part the map uses.
pub fn pose_location_fix(e: &PoseEstimate, ns: u64) -> LocationFix {
    let [[ee, en], [ne, nn]] = e.position_cov_m2;
    let covariance = if [ee, en, ne, nn].iter().all(|v| v.is_finite()) {
        vec![ee, en, 0.0, ne, nn, 0.0, 0.0, 0.0, 0.0]
    } else {
        Vec::new()
    };
    LocationFix {
        timestamp: Some(timestamp(ns)),
        frame_id: "pose".into(),
        latitude: e.position.lat_deg,
        longitude: e.position.lon_deg,
        altitude: 0.0,
        position_covariance_type: if covariance.is_empty() { 0 } else { 3 },
        position_covariance: covariance,
        heading: Some(e.heading_deg),
        color: Some(Color {
            r: 0.11,
            g: 0.31,
            b: 0.85,
            a: 1.0,
        }),
        ..Default::default()
    }
}

fn hdop_covariance(hdop: Option<f64>) -> Vec<f64> {
    // Rough: σ ≈ 2.5 m · HDOP horizontally; good enough for the Map panel's circle.
    match hdop {
        Some(h) if h.is_finite() => {
            let v = (2.5 * h).powi(2);
            vec![v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, 4.0 * v]
        }
        _ => Vec::new(),
    }
}

/// `Scan` as a foxglove `LaserScan`; "no echo" (0) becomes +∞ (nothing within range, as in
/// REP 117), so viewers do not draw a point at the scanner, and a masked beam (the robot's
/// own mount) becomes NaN, REP 117's "no valid measurement": neither a point nor free space.
pub fn laser_scan(scan: &Scan, ns: u64) -> LaserScan {
    let n = scan.ranges_m.len();
    let end = scan.angle(n.saturating_sub(1)).0;
    LaserScan {
        timestamp: Some(timestamp(ns)),
        frame_id: "laser".into(),
        pose: Some(identity_pose()),
        start_angle: scan.angle_min.0,
        end_angle: end,
        ranges: scan
            .ranges_m
            .iter()
            .enumerate()
            .map(|(i, &r)| {
                if scan.is_masked(i) {
                    f64::NAN
                } else if r > 0.0 && r.is_finite() {
                    f64::from(r)
                } else {
                    f64::INFINITY
                }
            })
            .collect(),
        intensities: Vec::new(),
    }
}

fn identity_pose() -> Pose {
    Pose {
        position: Some(Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}

fn arrow(deg: f64, length: f64, (r, g, b): (f64, f64, f64)) -> ArrowPrimitive {
    let half = deg.to_radians() / 2.0;
    ArrowPrimitive {
        pose: Some(Pose {
            position: Some(Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.05,
            }),
            orientation: Some(Quaternion {
                x: 0.0,
                y: 0.0,
                z: half.sin(),
                w: half.cos(),
            }),
        }),
        shaft_length: length * 0.8,
        shaft_diameter: 0.03,
        head_length: length * 0.2,
        head_diameter: 0.08,
        color: Some(Color { r, g, b, a: 1.0 }),
    }
}

fn markers(d: &Directions, ns: u64) -> SceneUpdate {
    let mut arrows = Vec::new();
    if let Some(a) = d.avoidance_deg {
        arrows.push(arrow(a, 1.5, (0.9, 0.1, 0.1)));
    }
    if let Some(n) = d.north_deg {
        arrows.push(arrow(n, 1.0, (0.1, 0.3, 0.95)));
    }
    if let Some(g) = d.goal_deg {
        arrows.push(arrow(g, 2.0, (0.1, 0.75, 0.2)));
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(ns)),
            frame_id: "base_link".into(),
            id: "directions".into(),
            frame_locked: true,
            arrows,
            ..Default::default()
        }],
    }
}

/// The map as a foxglove `Grid` in `odom`: one `uint8` field `occupancy` per cell (0 free,
/// 255 occupied, 128 never seen), rows from the lowest y as the `Grid` schema lays them out.
/// `None` when the image's size and its cells disagree.
pub fn map_grid(image: &MapImage, ns: u64) -> Option<Grid> {
    let cells = u64::from(image.width) * u64::from(image.height);
    if cells == 0 || cells != image.cells.len() as u64 {
        return None;
    }
    Some(Grid {
        timestamp: Some(timestamp(ns)),
        frame_id: "odom".into(),
        pose: Some(Pose {
            position: Some(Vector3 {
                x: image.origin[0],
                y: image.origin[1],
                z: 0.0,
            }),
            orientation: identity_pose().orientation,
        }),
        column_count: image.width,
        cell_size: Some(Vector2 {
            x: image.cell_m,
            y: image.cell_m,
        }),
        row_stride: image.width,
        cell_stride: 1,
        fields: vec![PackedElementField {
            name: "occupancy".into(),
            offset: 0,
            r#type: NumericType::Uint8 as i32,
        }],
        data: image.cells.clone().into(),
    })
}

/// The plan in `odom`: the path as a magenta line a little above the map, the carrot as a
/// sphere. A plan without a path sends the entity empty, which clears the last path.
pub fn plan_scene(plan: &Plan, ns: u64) -> SceneUpdate {
    let magenta = Color {
        r: 0.85,
        g: 0.27,
        b: 0.94,
        a: 1.0,
    };
    let lines = if plan.path.len() >= 2 {
        vec![LinePrimitive {
            r#type: foxglove::messages::line_primitive::Type::LineStrip as i32,
            pose: Some(identity_pose()),
            thickness: 0.04,
            scale_invariant: false,
            points: plan
                .path
                .iter()
                .map(|&[x, y]| Point3 { x, y, z: 0.02 })
                .collect(),
            color: Some(magenta),
            ..Default::default()
        }]
    } else {
        Vec::new()
    };
    let spheres = plan
        .carrot
        .map(|[x, y]| SpherePrimitive {
            pose: Some(Pose {
                position: Some(Vector3 { x, y, z: 0.05 }),
                orientation: identity_pose().orientation,
            }),
            size: Some(Vector3 {
                x: 0.12,
                y: 0.12,
                z: 0.12,
            }),
            color: Some(magenta),
        })
        .into_iter()
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(ns)),
            frame_id: "odom".into(),
            id: "plan".into(),
            frame_locked: true,
            lines,
            spheres,
            ..Default::default()
        }],
    }
}

/// The live parameters as foxglove parameters.
pub fn parameters(config: &Config) -> Vec<Parameter> {
    specs()
        .filter(|s| s.live)
        .filter_map(|s| {
            config
                .get_param(s.key)
                .map(|v| Parameter::float64(s.key, v))
        })
        .collect()
}

/// Parameters from Foxglove, applied through the [`Commander`].
#[derive(Debug, Clone)]
pub struct Params {
    pub commander: Commander,
}

impl ParameterHandler for Params {
    fn get(
        &self,
        _client: AnyClient,
        names: Vec<String>,
        _request_id: Option<String>,
        responder: GetParametersResponder,
    ) {
        let all = parameters(&self.commander.config());
        let out = if names.is_empty() {
            all
        } else {
            all.into_iter()
                .filter(|p| names.contains(&p.name))
                .collect()
        };
        responder.respond(out);
    }

    fn set(
        &self,
        _client: AnyClient,
        parameters: Vec<Parameter>,
        _request_id: Option<String>,
        responder: SetParametersResponder,
    ) {
        let client = responder.client();
        let mut applied = Vec::new();
        for p in parameters {
            let value = match &p.value {
                Some(ParameterValue::Float64(v)) => json!(v),
                Some(ParameterValue::Integer(v)) => json!(v),
                Some(ParameterValue::Bool(v)) => json!(v),
                Some(ParameterValue::String(v)) => json!(v),
                other => json!(format!("{other:?}")),
            };
            let cmd = Command::SetParam {
                key: p.name.clone(),
                value,
            };
            match self.commander.execute(cmd, "foxglove") {
                Ok(_) => {}
                Err(e) => client.send_error(e.to_string()),
            }
            // Echo the value in force, accepted or not, so the panel shows the truth.
            if let Some(v) = self.commander.config().get_param(&p.name) {
                applied.push(Parameter::float64(p.name, v));
            }
        }
        responder.respond(applied);
    }
}

fn json_service(
    name: &str,
    request_schema: Value,
    cmd: &'static str,
    commander: Commander,
) -> Service {
    let schema = ServiceSchema::new(format!("scout{name}")).with_request(
        "json",
        Schema::new(
            format!("scout{name}.Request"),
            "jsonschema",
            request_schema.to_string().into_bytes(),
        ),
    );
    Service::builder(name, schema).handler_fn(move |req| {
        let payload = req.payload();
        let mut body = if payload.iter().all(u8::is_ascii_whitespace) {
            json!({})
        } else {
            serde_json::from_slice::<Value>(payload).map_err(|e| format!("{cmd}: not JSON: {e}"))?
        };
        let Some(obj) = body.as_object_mut() else {
            return Err(format!("{cmd}: expected a JSON object"));
        };
        obj.insert("cmd".into(), json!(cmd));
        let reply = commander.execute_text(&body.to_string(), "foxglove");
        if reply["type"] == "ack" {
            Ok(reply.to_string().into_bytes())
        } else {
            Err(reply["message"].as_str().unwrap_or("refused").to_owned())
        }
    })
}

/// The services: `/set_goal {lat, lon}`, `/set_waypoints {points}`, `/estop {}`, `/resume {}`.
pub fn services(commander: &Commander) -> Vec<Service> {
    let num = json!({"type": "number"});
    vec![
        json_service(
            "/set_goal",
            json!({"type": "object", "properties": {"lat": num, "lon": num}, "required": ["lat", "lon"]}),
            "set_goal",
            commander.clone(),
        ),
        json_service(
            "/set_waypoints",
            json!({"type": "object", "properties": {"points": {"type": "array", "items": {"type": "array", "items": num, "minItems": 2, "maxItems": 2}}}, "required": ["points"]}),
            "set_waypoints",
            commander.clone(),
        ),
        json_service(
            "/estop",
            json!({"type": "object"}),
            "estop",
            commander.clone(),
        ),
        json_service(
            "/resume",
            json!({"type": "object"}),
            "resume",
            commander.clone(),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn north_takes_the_receivers_variation_as_the_navigator_does() {
        let sensors = Sensors {
            stamp: Stamp::now(),
            seq: 1,
            board_time_ms: 0,
            heading: Some(scout_types::Heading { magnetic_deg: 10.0 }),
            ultrasonic: Default::default(),
            currents: Default::default(),
            battery: scout_types::Volts(12.0),
        };
        let config = Config::default();
        let north = |variation| {
            Directions::new(None, Some(&sensors), &GoalState::Idle, &config, variation)
                .north_deg
                .unwrap_or(f64::NAN)
        };
        // Facing 10° magnetic: north 10° to the left; with 5° east variation, 15° true.
        assert!((north(None) - 10.0).abs() < 1e-9, "{}", north(None));
        assert!(
            (north(Some(5.0)) - 15.0).abs() < 1e-9,
            "{}",
            north(Some(5.0))
        );
        // A configured declination wins over the receiver's (`declination_source = "auto"`).
        let mut configured = Config::default();
        configured.gps.declination_deg = -2.0;
        let d = Directions::new(
            None,
            Some(&sensors),
            &GoalState::Idle,
            &configured,
            Some(5.0),
        );
        assert!((d.north_deg.unwrap_or(f64::NAN) - 8.0).abs() < 1e-9);
    }

    /// The shipped layout only names topics and services Scout has.
    #[test]
    fn layout_refers_to_real_topics_and_services() {
        let layout: Value =
            serde_json::from_str(include_str!("../../../docs/foxglove-layout.json")).unwrap();
        let services = ["/set_goal", "/set_waypoints", "/estop", "/resume"];
        let mut named = Vec::new();
        fn walk(v: &Value, out: &mut Vec<String>) {
            match v {
                Value::String(s) if s.starts_with('/') => out.push(s.clone()),
                Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
                Value::Object(o) => o.iter().for_each(|(k, x)| {
                    if k.starts_with('/') {
                        out.push(k.clone());
                    }
                    walk(x, out);
                }),
                _ => {}
            }
        }
        walk(&layout["configById"], &mut named);
        assert!(named.len() > 10);
        for n in named {
            let topic = n.split('.').next().unwrap_or(&n);
            assert!(
                TOPIC_NAMES.contains(&topic) || services.contains(&topic),
                "layout names {n}, which Scout does not publish"
            );
        }
    }

    #[test]
    fn the_map_is_a_grid_at_its_origin_in_odom() {
        let img = MapImage {
            width: 3,
            height: 2,
            cell_m: 0.05,
            origin: [1.0, -2.0],
            cells: vec![0, 128, 255, 128, 128, 0],
        };
        let g = map_grid(&img, 1).unwrap();
        assert_eq!(g.frame_id, "odom");
        assert_eq!((g.column_count, g.row_stride, g.cell_stride), (3, 3, 1));
        let p = g.pose.unwrap().position.unwrap();
        assert_eq!((p.x, p.y), (1.0, -2.0));
        assert_eq!(g.cell_size.unwrap().x, 0.05);
        assert_eq!(g.data.as_ref(), img.cells.as_slice());
        assert_eq!(g.fields[0].r#type, NumericType::Uint8 as i32);
        let bad = MapImage {
            cells: vec![0; 5],
            ..img
        };
        assert!(map_grid(&bad, 1).is_none(), "size and cells disagree");
    }

    #[test]
    fn the_pose_goes_to_the_map_with_its_covariance_in_enu() {
        let now = Stamp::now();
        let p = scout_types::GeoPoint {
            lat_deg: 51.0,
            lon_deg: 7.0,
        };
        let mut e = PoseEstimate::standing(now, p, 90.0, [[0.25, 0.1], [0.1, 0.64]]);
        let m = pose_location_fix(&e, 7);
        assert_eq!((m.latitude, m.longitude), (51.0, 7.0));
        assert_eq!(m.heading, Some(90.0));
        // Row-major ENU: east-east, east-north, east-up; north-east, north-north, ...
        assert_eq!(
            m.position_covariance,
            vec![0.25, 0.1, 0.0, 0.1, 0.64, 0.0, 0.0, 0.0, 0.0]
        );
        assert_eq!(m.position_covariance_type, 3);
        // A covariance that is not finite is not drawn as known.
        e.position_cov_m2[0][0] = f64::INFINITY;
        let m = pose_location_fix(&e, 7);
        assert!(m.position_covariance.is_empty());
        assert_eq!(m.position_covariance_type, 0);
    }

    #[test]
    fn the_path_is_a_line_and_a_plan_without_one_clears_it() {
        let plan = Plan {
            stamp: Stamp::now(),
            state: scout_types::plan::PlanState::Ok,
            path: vec![[0.0, 0.0], [0.5, 0.1], [1.0, 0.3]],
            carrot: Some([0.5, 0.1]),
            cost: 1.1,
        };
        let e = &plan_scene(&plan, 1).entities[0];
        assert_eq!((e.frame_id.as_str(), e.id.as_str()), ("odom", "plan"));
        assert_eq!(e.lines[0].points.len(), 3);
        assert_eq!(e.lines[0].points[2].y, 0.3);
        assert_eq!(e.spheres.len(), 1);
        let none = Plan::without_path(Stamp::now(), scout_types::plan::PlanState::NoGoal);
        let e = &plan_scene(&none, 1).entities[0];
        assert!(e.lines.is_empty() && e.spheres.is_empty());
    }

    #[test]
    fn no_echo_becomes_infinity_and_angles_span_the_scan() {
        let scan = Scan {
            stamp: Stamp::now(),
            angle_min: scout_types::Radians::from_deg(-135.0),
            angle_step: scout_types::Radians::from_deg(1.0),
            ranges_m: (0..271).map(|i| if i == 5 { 0.0 } else { 2.0 }).collect(),
            masked: Vec::new(),
            max_range: scout_types::Meters(4.0),
            device: Default::default(),
        };
        let ls = laser_scan(&scan, 1_000_000_000);
        assert_eq!(ls.ranges.len(), 271);
        assert!(ls.ranges[5].is_infinite());
        assert_eq!(ls.ranges[6], 2.0);
        assert!((ls.start_angle.to_degrees() + 135.0).abs() < 1e-9);
        assert!((ls.end_angle.to_degrees() - 135.0).abs() < 1e-9);
    }

    #[test]
    fn a_masked_beam_becomes_nan_neither_point_nor_free() {
        let mut scan = Scan {
            stamp: Stamp::now(),
            angle_min: scout_types::Radians::from_deg(-135.0),
            angle_step: scout_types::Radians::from_deg(1.0),
            ranges_m: (0..271).map(|i| if i == 1 { 0.0 } else { 0.04 }).collect(),
            masked: Vec::new(),
            max_range: scout_types::Meters(4.0),
            device: Default::default(),
        };
        scan.set_masked(|i| i <= 1);
        let ls = laser_scan(&scan, 1);
        assert!(ls.ranges[0].is_nan() && ls.ranges[1].is_nan());
        assert_eq!(
            ls.ranges[2],
            f64::from(0.04f32),
            "an unmasked hit stays a hit"
        );
    }
}
