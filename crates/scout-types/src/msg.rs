//! The messages the actors exchange, grouped by producer. Every message carries the time it
//! was measured; ranges, angles and speeds are SI.
//!
//! Data flows one way (see `docs/architecture.md`):
//! laser → `Scan` → fuzzy → `Avoidance` → arbiter → `DriveCommand` → arm link → board;
//! arm link → `Sensors`, NMEA → gps → `GpsFix`, `GoalDirection` → arbiter.

use crate::Stamp;
use crate::units::{Amperes, GeoPoint, Meters, MetersPerSecond, Radians, RadiansPerSecond, Volts};
use serde::{Deserialize, Serialize};

// ---------------------------------------------------------------------------------------------
// laser → fuzzy, arbiter, telemetry

/// One laser scan in the robot frame.
///
/// `ranges_m[i]` is the range of the beam at robot angle `angle_min + i·angle_step`
/// (CCW positive, 0 = straight ahead). A range of exactly `0.0` means **no echo** (nothing
/// within range), as on the device. A **masked** beam ([`Scan::is_masked`]: its echo is closer
/// than `laser.min_range_m` or it lies in a `laser.mask` sector, i.e. the scanner sees its own
/// mount there) is neither: not an obstacle, and not free space either, because whatever lies
/// behind the mount is unknown. Use [`Scan::hit`] (`None` for both) and [`Scan::is_masked`]
/// rather than reading the raw value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scan {
    /// When the last byte of the telegram was received (the device clock is not ours).
    #[serde(skip, default = "Stamp::now")]
    pub stamp: Stamp,
    /// Robot-frame angle of beam 0.
    pub angle_min: Radians,
    /// Robot-frame angle between consecutive beams (negative for a mirrored scanner).
    pub angle_step: Radians,
    /// Ranges in metres; 0.0 = no echo. A masked beam keeps what the device measured (for
    /// display); it is not a hit.
    pub ranges_m: Vec<f32>,
    /// `masked[i]` is true when beam `i` is masked; a beam past the end is not masked, so the
    /// vector ends at the last masked beam and is empty when none is. Written to JSON as the
    /// list of masked beam indices.
    #[serde(
        default,
        skip_serializing_if = "Vec::is_empty",
        with = "masked_indices"
    )]
    pub masked: Vec<bool>,
    /// The device's maximum range (a TiM310: 4 m). Used to treat "no echo" as free space.
    pub max_range: Meters,
    /// Device counters and time stamps, for gap detection and latency figures.
    pub device: ScanDeviceInfo,
}

/// What the device itself says about a scan.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ScanDeviceInfo {
    /// Device serial number from the telegram header.
    pub serial: u32,
    /// Telegram counter (increments per telegram sent).
    pub telegram_counter: u16,
    /// Scan counter (increments per revolution); a jump of more than 1 is a lost scan.
    pub scan_counter: u16,
    /// Device time since power-on at the start of the scan, microseconds.
    pub time_since_start_us: u32,
    /// Device time of transmission, microseconds.
    pub time_of_transmission_us: u32,
    /// Scan frequency the device reports, Hz.
    pub scan_frequency_hz: f64,
}

impl Scan {
    /// The robot-frame angle of beam `i`.
    #[inline]
    pub fn angle(&self, i: usize) -> Radians {
        Radians(self.angle_min.0 + self.angle_step.0 * i as f64)
    }

    /// The range of beam `i`, or `None` for no echo, a masked beam (or out of bounds).
    #[inline]
    pub fn hit(&self, i: usize) -> Option<Meters> {
        match self.ranges_m.get(i) {
            Some(&r) if r > 0.0 && r.is_finite() && !self.is_masked(i) => {
                Some(Meters(f64::from(r)))
            }
            _ => None,
        }
    }

    /// Whether beam `i` is masked: neither an obstacle nor free space.
    #[inline]
    pub fn is_masked(&self, i: usize) -> bool {
        self.masked.get(i).copied().unwrap_or(false)
    }

    /// How many beams are masked.
    pub fn masked_count(&self) -> usize {
        self.masked.iter().filter(|&&m| m).count()
    }

    /// Marks the beams for which `masked` holds (and unmarks the others), keeping the
    /// vector's form: it ends at the last masked beam.
    pub fn set_masked(&mut self, masked: impl Fn(usize) -> bool) {
        self.masked.clear();
        let n = self.ranges_m.len();
        if let Some(last) = (0..n).rfind(|&i| masked(i)) {
            self.masked.extend((0..=last).map(&masked));
        }
    }

    /// Every beam as `(angle, range)`, with `None` for no echo or a masked beam.
    pub fn beams(&self) -> impl Iterator<Item = (Radians, Option<Meters>)> + '_ {
        (0..self.ranges_m.len()).map(|i| (self.angle(i), self.hit(i)))
    }

    /// Age of the scan at `now`.
    pub fn age(&self, now: Stamp) -> std::time::Duration {
        now.saturating_duration_since(self.stamp)
    }
}

/// `Scan::masked` on the wire: the indices of the masked beams (a handful, where a vector of
/// booleans would double the size of a recorded scan). Indices are `u16`, so a file cannot
/// make a reader allocate more than 64 K flags.
mod masked_indices {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(masked: &[bool], s: S) -> Result<S::Ok, S::Error> {
        let indices: Vec<u16> = masked
            .iter()
            .enumerate()
            .filter(|(_, m)| **m)
            .filter_map(|(i, _)| u16::try_from(i).ok())
            .collect();
        indices.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<bool>, D::Error> {
        let indices = Vec::<u16>::deserialize(d)?;
        let mut masked = vec![false; indices.iter().max().map_or(0, |&m| usize::from(m) + 1)];
        for i in indices {
            masked[usize::from(i)] = true;
        }
        Ok(masked)
    }
}

// ---------------------------------------------------------------------------------------------
// arm link → gps, arbiter, telemetry

/// A compass reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Heading {
    /// Degrees clockwise from **magnetic** north, [0, 360).
    pub magnetic_deg: f64,
}

/// The three ultrasonic sensors: front-left, front, front-right. `None` = no echo.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Ultrasonic {
    /// Ranges in the order front-left, front, front-right.
    pub ranges: [Option<Meters>; 3],
}

impl Ultrasonic {
    /// Robot-frame directions of the three sensors' axes (front-left, front, front-right).
    pub const AXES_DEG: [f64; 3] = [30.0, 0.0, -30.0];
}

/// Current draw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Currents {
    /// Main computer and ARM board.
    pub electronics: Amperes,
    /// The six motors together.
    pub motors: Amperes,
}

/// One sensor frame of the ARM board, in SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sensors {
    /// When the host received the frame.
    #[serde(skip, default = "Stamp::now")]
    pub stamp: Stamp,
    /// The board's frame sequence number.
    pub seq: u32,
    /// The board's clock, milliseconds since its start.
    pub board_time_ms: u32,
    /// Compass; `None` when the board reports the compass as failed.
    pub heading: Option<Heading>,
    pub ultrasonic: Ultrasonic,
    pub currents: Currents,
    pub battery: Volts,
}

/// Raw NMEA bytes as they arrived (passed through by the ARM board, or read from a receiver's
/// serial port). Framing into sentences is the GPS actor's job, so chunks may split sentences.
#[derive(Debug, Clone, PartialEq)]
pub struct NmeaChunk {
    /// When the host received these bytes.
    pub stamp: Stamp,
    pub bytes: Vec<u8>,
}

// ---------------------------------------------------------------------------------------------
// gps → arbiter, telemetry

/// NMEA fix quality (GGA field 6), with RTK kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FixQuality {
    #[default]
    Invalid,
    Gps,
    Dgps,
    Pps,
    RtkFixed,
    RtkFloat,
    Estimated,
    Manual,
    Simulation,
}

impl FixQuality {
    /// Whether the receiver claims a real (measured) position.
    pub fn is_measured(self) -> bool {
        matches!(
            self,
            Self::Gps | Self::Dgps | Self::Pps | Self::RtkFixed | Self::RtkFloat
        )
    }
}

/// One GPS epoch, combined from the sentences that share a UTC time stamp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GpsFix {
    /// When the host received the last sentence of the epoch.
    #[serde(skip, default = "Stamp::now")]
    pub stamp: Stamp,
    /// UTC time of day of the epoch, seconds since midnight.
    pub utc_time_s: Option<f64>,
    pub position: Option<GeoPoint>,
    pub altitude: Option<Meters>,
    pub quality: FixQuality,
    pub satellites: Option<u8>,
    pub hdop: Option<f64>,
    /// Course over ground, degrees clockwise from true north.
    pub course_deg: Option<f64>,
    pub speed: Option<MetersPerSecond>,
    /// True heading from a dual-antenna receiver (HDT), degrees.
    pub true_heading_deg: Option<f64>,
    /// Magnetic variation the receiver reports in RMC (from its field model, e.g. WMM),
    /// degrees, east positive: true = magnetic + variation. The latest one it reported, this
    /// epoch or an earlier one (RMC may come at 1 Hz beside 10 Hz GGA); `None` before the
    /// first, or from a receiver that leaves the field empty.
    #[serde(default)]
    pub magnetic_variation_deg: Option<f64>,
    /// Passed the acceptance rules and the hysteresis: safe to navigate by.
    pub trusted: bool,
    /// Why it is not trusted (`None` when trusted).
    pub distrust: Option<String>,
}

/// What the GPS navigator says about the goal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum GoalState {
    /// No goal set.
    Idle,
    /// A goal is set but there is no trusted fix (or no heading): direction unknown.
    NoFix {
        /// Index of the active waypoint.
        waypoint: usize,
    },
    /// Steering to the active waypoint.
    Seeking {
        waypoint: usize,
        /// The direction to steer in the robot frame, CCW positive: toward the waypoint
        /// (`mission.track = "direct"`), or toward the look-ahead point on the leg's line
        /// (`"line"`).
        relative: Radians,
        /// That direction's bearing from true north, clockwise, [0, 360).
        bearing_deg: f64,
        /// Distance to the active waypoint itself.
        distance: Meters,
        /// Where the robot stands on the route.
        #[serde(default)]
        leg: Leg,
    },
    /// Arrived at `waypoint`, which asks for a pause: standing still for `left_s` more.
    Paused { waypoint: usize, left_s: f64 },
    /// The last waypoint is within the arrival radius.
    Reached,
}

/// The robot on the route while it seeks a waypoint: the line tracking's figures, the
/// progress the dashboard shows, and the speed limit the arbiter applies.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Leg {
    /// Distance from the leg's line, m, positive when the robot is to the right of it
    /// (looking along the leg); `None` with `mission.track = "direct"`.
    pub xtrack_m: Option<f64>,
    /// Along the route from the robot to its end (to the active waypoint, then the legs
    /// after it), m.
    pub remaining_m: f64,
    /// The active waypoint's speed limit, m/s (`None`: the configured speeds).
    pub speed_limit_mps: Option<f64>,
    /// Distance to the point steered at on the line, m (`None` with `"direct"`). With
    /// `mission.planner_goal = "lookahead"` (the default) the local planner is sent toward it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aim_m: Option<f64>,
    /// With `"line"`: where the leg's line lies from the robot. With
    /// `mission.planner_goal = "waypoint"` the local planner is sent to the waypoint itself and
    /// keeps near this line (an L1 point just behind an obstacle on the line can trap it);
    /// without a plan the robot steers at `relative` as above.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub line: Option<LegLine>,
}

/// The leg's line seen from the robot, as [`GoalState::Seeking`] gives the goal: directions
/// in the robot frame (CCW positive) at the heading of the goal's stamp. Its end is the
/// active waypoint (`distance` away).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LegLine {
    /// Direction to the active waypoint, rad.
    pub to_rad: f64,
    /// Direction to the leg's start (the previous waypoint, or where the mission started),
    /// rad.
    pub from_rad: f64,
    /// Distance to the leg's start, m.
    pub from_m: f64,
}

/// Output of the GPS navigator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoalDirection {
    /// The time of the fix (or compass reading, whichever is older) it was computed from.
    #[serde(skip, default = "Stamp::now")]
    pub stamp: Stamp,
    pub state: GoalState,
}

// ---------------------------------------------------------------------------------------------
// fuzzy → arbiter, telemetry

/// Direction of a rotation in place.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Turn {
    Left,
    Right,
}

impl Turn {
    /// +1 for left (CCW), −1 for right.
    pub fn sign(self) -> f64 {
        match self {
            Self::Left => 1.0,
            Self::Right => -1.0,
        }
    }
}

/// Output of the fuzzy navigator for one scan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Avoidance {
    /// The stamp of the scan it was computed from.
    #[serde(skip, default = "Stamp::now")]
    pub stamp: Stamp,
    /// Avoidance direction γ in the robot frame, CCW positive, [−π/2, π/2].
    pub gamma: Radians,
    /// Virtual-street speed.
    pub speed: MetersPerSecond,
    /// `Some` when the street is blocked (dto < dto_min) and the robot must rotate in place.
    pub rotate: Option<Turn>,
    /// Distance to the nearest obstacle on the street; `None` when the street is free.
    pub dto: Option<Meters>,
    /// The scan counter it was computed from.
    pub scan_counter: u16,
    /// When the navigator finished it (the scan's own time is `stamp`).
    #[serde(skip, default = "Stamp::now")]
    pub computed: Stamp,
}

// ---------------------------------------------------------------------------------------------
// arbiter → arm link, telemetry

/// Which behaviour (subsumption layer) produced a drive command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Behaviour {
    /// Emergency stop from the GUI (or shutdown).
    EmergencyStop,
    /// A safety stop: stale scan, lost link, failed pre-flight.
    SafetyStop,
    /// The footprint safety layer limited or replaced the command.
    Safety,
    /// Backing away from a boxed-in position.
    BackOff,
    /// Boxed in on all sides: stopped.
    BoxedIn,
    /// Following an obstacle boundary out of a pocket.
    Escape,
    /// Steering along the local planner's path (at its carrot).
    FollowingPlan,
    /// Fuzzy obstacle avoidance.
    Avoidance,
    /// Steering toward the GPS goal.
    GoalSeeking,
    /// No trusted fix; behaving as configured.
    NoFix,
    /// Goal reached; stopped.
    GoalReached,
    /// No goal set; stopped.
    Idle,
}

/// Forward speed and turn rate, and the left/right wheel speeds they were mixed into.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DriveCommand {
    /// The stamp of the newest input it was decided on (scan or tick).
    #[serde(skip, default = "Stamp::now")]
    pub stamp: Stamp,
    pub linear: MetersPerSecond,
    pub angular: RadiansPerSecond,
    /// Left wheel speed (skid-steer mixing).
    pub left: MetersPerSecond,
    /// Right wheel speed.
    pub right: MetersPerSecond,
    pub behaviour: Behaviour,
    /// Which scan it answers and when each stage before it was done.
    #[serde(skip)]
    pub provenance: Provenance,
}

/// Where a drive command came from, stamped at each stage of the control path: the scan it
/// answers, the navigator's output for that scan, the decision. The link adds the write
/// ([`DriveReport`]), so the path of every scan can be timed from the messages themselves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Provenance {
    /// The counter and stamp (last byte received) of the scan the decision answers; `None`
    /// for a decision no new scan caused (a tick, an e-stop, a state change).
    pub scan: Option<(u16, Stamp)>,
    /// When the navigator's output for that scan was computed.
    pub avoided: Option<Stamp>,
    /// When the arbiter's decision was made.
    pub decided: Option<Stamp>,
}

/// What the ARM link did with one drive command: sent it, or kept the command in force (the
/// wheels on the wire were unchanged, so the repeat carries it; see the link's drive rule).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriveReport {
    pub provenance: Provenance,
    /// When the link took the command.
    pub handled: Stamp,
    /// The frame that carried it, when one was written: its `Drive` sequence number (`None`
    /// for a `Stop`) and when the link began to encode and write it.
    pub frame: Option<(Option<u32>, Stamp)>,
}

impl DriveCommand {
    /// A command that stops the motors.
    pub fn stop(stamp: Stamp, behaviour: Behaviour) -> Self {
        Self {
            stamp,
            linear: MetersPerSecond(0.0),
            angular: RadiansPerSecond(0.0),
            left: MetersPerSecond(0.0),
            right: MetersPerSecond(0.0),
            behaviour,
            provenance: Provenance::default(),
        }
    }

    /// Whether this command moves the wheels.
    pub fn is_stop(&self) -> bool {
        self.left.0 == 0.0 && self.right.0 == 0.0
    }
}

/// Why the arbiter decided what it did: published for the GUI and the recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionTrace {
    #[serde(skip, default = "Stamp::now")]
    pub stamp: Stamp,
    /// The layer that decided.
    pub behaviour: Behaviour,
    /// A short human-readable reason ("scan 0.31 s old", "left side blocked at 0.28 m").
    pub reason: String,
}

/// The arbiter's dead-reckoned pose in the odometry frame, published after each decision:
/// where the robot is now, and where it was when the scan of that decision was taken (the
/// pose the planner maps that scan from).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeadReckoning {
    #[serde(skip, default = "Stamp::now")]
    pub stamp: Stamp,
    pub pose: crate::plan::OdomPose,
    /// The stamp of the scan the decision used, and the pose at that stamp.
    #[serde(skip)]
    pub at_scan: Option<(Stamp, crate::plan::OdomPose)>,
    /// Where the goal lies in the odometry frame as the decision saw it (its GPS direction
    /// turned by the robot's rotation since, and its distance), when there is one.
    pub goal: Option<[f64; 2]>,
    /// The latest stall's mark (the planner marks it in its map once, on a new `seq`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stall: Option<StallMark>,
    /// With `mission.track = "line"` and `mission.planner_goal = "waypoint"`: the leg's line
    /// in the odometry frame, from its start to the waypoint (`goal` is then the waypoint):
    /// the planner's search keeps near it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub line: Option<[[f64; 2]; 2]>,
}

/// Where a stall held the robot: a lethal disc in the odometry frame, marked by the arbiter's
/// stall layer and, in `nav.mode = "planner"`, by the planner in its map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StallMark {
    /// Counts the stalls since the arbiter started (1 for the first): a new one is a new mark.
    pub seq: u32,
    /// Centre of the disc in the odometry frame, m.
    pub x: f64,
    pub y: f64,
    pub radius_m: f64,
}

/// The stall detector's telemetry, published by the arbiter after each decision that
/// changed it (health and trace: the dashboard and `scout sim` show it).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StallStatus {
    /// Stalls detected since the start.
    pub count: u32,
    /// The last stall: when (s since the arbiter started), where (odometry frame, m, and the
    /// latest fix's latitude and longitude when there was one), and how long its signs had
    /// held when it was declared.
    pub last: Option<StallEvent>,
    /// Set when `stall.max_stalls` stalls within `stall.window_s` ended the mission: why.
    pub mission_ended: Option<String>,
}

/// One detected stall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StallEvent {
    /// When it was declared.
    #[serde(skip, default = "Stamp::now")]
    pub stamp: Stamp,
    /// Seconds since the arbiter's first decision.
    pub t_s: f64,
    /// The robot's position then, odometry frame, m.
    pub odom: [f64; 2],
    /// The latest fix's position then, if there was one.
    pub position: Option<GeoPoint>,
    /// The motor current that declared it, A.
    pub current_a: f64,
    /// How long the signs of the stall had held, s (the debounce and more).
    pub held_s: f64,
}

// ---------------------------------------------------------------------------------------------
// telemetry (GUI) → arbiter, gps

/// A mission: the ordered waypoints to visit. An empty list means no goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Mission {
    pub waypoints: Vec<GeoPoint>,
    /// What each waypoint asks besides its position (a mission file's radius, speed limit,
    /// pause), by index; a waypoint past the end asks nothing.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub options: Vec<WaypointOptions>,
    /// Incremented on every change, so a navigator can tell a new mission from the old one.
    pub revision: u64,
}

impl Mission {
    /// The options of waypoint `i` (none set for a waypoint without any).
    pub fn options(&self, i: usize) -> WaypointOptions {
        self.options.get(i).copied().unwrap_or_default()
    }
}

/// What one waypoint asks besides its position; `None` = the configuration's value.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WaypointOptions {
    /// Arrival radius, m (instead of `gps.arrival_radius_m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    /// Speed limit on the leg to this waypoint, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_mps: Option<f64>,
    /// Standing still at the waypoint before the next leg, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pause_s: Option<f64>,
}

/// The emergency-stop state. Carried on a `watch` channel, never a queue, so it can never be
/// dropped or delayed behind other commands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EStop {
    pub engaged: bool,
    /// Incremented on every change.
    pub revision: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan(ranges: Vec<f32>) -> Scan {
        Scan {
            stamp: Stamp::now(),
            angle_min: Radians::from_deg(-135.0),
            angle_step: Radians::from_deg(1.0),
            ranges_m: ranges,
            masked: Vec::new(),
            max_range: Meters(4.0),
            device: ScanDeviceInfo::default(),
        }
    }

    #[test]
    fn zero_range_is_no_echo() {
        let s = scan(vec![0.0, 1.5, f32::NAN]);
        assert_eq!(s.hit(0), None);
        assert_eq!(s.hit(1), Some(Meters(1.5)));
        assert_eq!(s.hit(2), None);
        assert_eq!(s.hit(3), None);
    }

    #[test]
    fn a_masked_beam_is_no_hit_and_says_so() {
        let mut s = scan(vec![0.03, 1.5, 0.0, 2.0, 0.0]);
        s.set_masked(|i| i == 0 || i == 2);
        assert_eq!(s.masked, vec![true, false, true]);
        assert_eq!((s.hit(0), s.is_masked(0)), (None, true));
        assert_eq!((s.hit(1), s.is_masked(1)), (Some(Meters(1.5)), false));
        // A masked beam without an echo is still masked, not "free to max range".
        assert_eq!((s.hit(2), s.is_masked(2)), (None, true));
        assert_eq!((s.hit(3), s.is_masked(3)), (Some(Meters(2.0)), false));
        assert!(!s.is_masked(4) && !s.is_masked(99));
        assert_eq!(s.masked_count(), 2);
        assert_eq!(s.beams().filter(|(_, r)| r.is_some()).count(), 2);
        s.set_masked(|_| false);
        assert!(s.masked.is_empty());
    }

    #[test]
    fn the_mask_goes_to_json_as_indices_and_back() {
        let mut s = scan(vec![1.0; 271]);
        s.set_masked(|i| i <= 1 || (240..=243).contains(&i));
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(v["masked"], serde_json::json!([0, 1, 240, 241, 242, 243]));
        let back: Scan = serde_json::from_value(v).unwrap();
        assert_eq!(back.masked, s.masked);
        let plain = serde_json::to_value(scan(vec![1.0; 3])).unwrap();
        assert!(plain.get("masked").is_none(), "{plain}");
        let old: Scan = serde_json::from_value(plain).unwrap();
        assert!(old.masked.is_empty());
        let mut bad = serde_json::to_value(&s).unwrap();
        bad["masked"] = serde_json::json!([70000]);
        assert!(serde_json::from_value::<Scan>(bad).is_err());
    }

    #[test]
    fn beam_135_of_a_tim310_is_straight_ahead() {
        let s = scan(vec![1.0; 271]);
        assert!(s.angle(135).0.abs() < 1e-12);
        assert!((s.angle(270).deg() - 135.0).abs() < 1e-9);
    }

    #[test]
    fn stop_is_a_stop() {
        assert!(DriveCommand::stop(Stamp::now(), Behaviour::SafetyStop).is_stop());
    }
}
