//! The sans-I/O arbiter: subsumption over the behaviours, the footprint safety layer,
//! hysteresis, pocket escape and drive shaping. No channels, no clocks: [`Arbiter::step`]
//! takes the latest value of every input and the time.

use crate::geometry::{
    Footprint, Point, Pose, Sweep, SweepChecker, SweepResult, corridor_clearance,
    speed_to_stop_within,
};
use crate::memory::{Odometry, PointMemory};
use crate::shaping::{Shaped, Shaper, mix};
use scout_types::angle::wrap_pi;
use scout_types::config::{Config, NavMode, NoFixPolicy};
use scout_types::health::LinkState;
use scout_types::{
    Avoidance, Behaviour, DecisionTrace, DriveCommand, EStop, GoalDirection, GoalState,
    MetersPerSecond, RadiansPerSecond, Scan, Sensors, Stamp, Turn, Ultrasonic,
};
use std::fmt::Write as _;
use std::sync::Arc;
use std::time::Duration;

/// Below this the robot counts as not driving, m/s.
const V_EPS: f64 = 1e-3;
/// Below this the robot counts as not turning, rad/s.
const W_EPS: f64 = 1e-3;
/// A speed limit below this is no motion worth making: the path counts as blocked, m/s.
const V_MIN: f64 = 0.02;
/// Scan and memory points farther than this from the rotation centre are not collected, m.
const RELEVANT_M: f64 = 3.0;
/// Scan points farther than this are not remembered, m.
const REMEMBER_M: f64 = 2.0;
/// Scans remembered for "was the rear in view lately" (a minute at 15 Hz).
const VIEWS_MAX: usize = 900;
/// A scan saw the current rear if the rear direction was within this of its heading, rad.
const REAR_VIEW_RAD: f64 = 100.0 * std::f64::consts::PI / 180.0;
/// ... and the robot drove at most this far since, m.
const REAR_VIEW_TRAVEL_M: f64 = 1.0;
/// Extra distance the path behind must be free for when backing away, m.
const BACKOFF_LOOK_M: f64 = 0.10;
/// Turn rate mixed into a back-off arc, rad/s.
const BACKOFF_TURN: f64 = 0.4;
/// A back-off episode ends once the robot is this far from where it began (or
/// `backoff_max_m` + 0.2 m when that is more): it got out of the spot, not just back into it.
const BACKOFF_CLEAR_M: f64 = 0.6;
/// A back-off episode also ends after this long without backing, s.
const BACKOFF_QUIET_S: f64 = 5.0;
/// Backed less than this in the episode counts as not backed yet, m.
const NOT_BACKED_M: f64 = 1e-3;
/// Look-ahead of the boundary follower's free-direction test, m (beyond the front).
const FOLLOW_LOOK_M: f64 = 0.8;
/// Look-ahead of the "goal direction free" leave test, m (at most the goal distance).
const LEAVE_LOOK_M: f64 = 1.5;
/// An escape is left only this much closer to the goal than where it began, m.
const LEAVE_GAIN_M: f64 = 0.2;
/// Escape forward speed, as a fraction of `speed.v_max_mps`.
const ESCAPE_SPEED: f64 = 0.6;
/// Beyond this heading error the boundary follower turns in place, rad.
const FOLLOW_TURN_RAD: f64 = 0.6;
/// A blocked street is driven through when the footprint is free along γ for this long, m.
const THROUGH_LOOK_M: f64 = 0.6;
/// ... at this fraction of `speed.v_max_mps`.
const THROUGH_SPEED: f64 = 0.4;
/// A side counts as free for a rotation in place only with this much room to turn, rad.
const ROOM_TO_TURN_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// Ultrasonic cone: the axis and this much either side, rad.
const ULTRASONIC_HALF_CONE: f64 = 0.13;
/// However much new ground it reaches, one escape fails after this many `escape_timeout_s`
/// (so that a goal that never comes closer still ends in "escapes failed").
const ESCAPE_CAP_TIMEOUTS: f64 = 4.0;
/// Backing along the trail aims at a pose of it this far away, m…
const TRAIL_NEAR_M: f64 = 0.15;
const TRAIL_FAR_M: f64 = 0.5;
/// …held at most this far from the current heading, rad.
const TRAIL_MAX_TURN_RAD: f64 = 0.6;
/// An escape's goal side, when the goal is behind, changes only when the goal is more than
/// this far from straight behind on the other side.
const BEHIND_HYSTERESIS_RAD: f64 = 30.0 * std::f64::consts::PI / 180.0;

/// The latest value of everything the arbiter decides on.
#[derive(Debug, Clone)]
pub struct ArbiterInputs {
    /// The latest scan (robot-frame angles, ranges from the laser mount).
    pub scan: Option<Arc<Scan>>,
    /// The fuzzy navigator's output for (usually) that scan.
    pub avoidance: Option<Avoidance>,
    pub goal: GoalDirection,
    /// The latest sensor frame of the ARM board (ultrasonic, compass).
    pub sensors: Option<Sensors>,
    /// State of the ARM board link (`LinkHealth::state`).
    pub link: LinkState,
    /// State of the laser driver (`LaserHealth::state`).
    pub laser: LinkState,
    pub estop: EStop,
}

impl ArbiterInputs {
    /// Nothing known yet: no scan, no goal, links connecting. The arbiter stops on this.
    pub fn new(now: Stamp) -> Self {
        Self {
            scan: None,
            avoidance: None,
            goal: GoalDirection {
                stamp: now,
                state: GoalState::Idle,
            },
            sensors: None,
            link: LinkState::Connecting,
            laser: LinkState::Connecting,
            estop: EStop::default(),
        }
    }
}

/// Avoidance or goal seeking, for the handover hysteresis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handover {
    GoalSeeking,
    Avoiding,
}

/// An escape from a pocket in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EscapeState {
    /// The committed side: `Left` turns left around the obstacle, keeping it on the right.
    pub side: Turn,
    pub started: Stamp,
    /// When this escape last reached ground the robot had not been on (for this waypoint):
    /// `escape_timeout_s` runs from here, so following a long boundary out of a deep pocket
    /// goes on while circling the same ground fails.
    pub last_new_ground: Stamp,
    /// Goal distance where the escape began (the Bug2 leave condition must beat it).
    pub enter_distance: f64,
}

/// Cells of the ground the robot has been on since the current waypoint was set: a coarse
/// grid in the odometry frame (drift over a few minutes is far below a cell), each with the
/// time it was first entered.
#[derive(Debug, Clone, Default)]
struct Visited {
    cells: std::collections::HashMap<(i32, i32), Stamp>,
}

impl Visited {
    /// A cell's side, m.
    const CELL_M: f64 = 0.5;
    /// Cells entered this recently are the robot's own track, not ground it comes back to.
    const RECENT_S: f64 = 5.0;
    /// Bound on memory over a very long mission leg (200 000 cells of 0.25 m², 5 ha, a few
    /// MB); past it the grid starts again.
    const MAX_CELLS: usize = 200_000;

    /// Marks the cell under (`x`, `y`); whether it is new ground: no cell of its 3×3
    /// neighbourhood (±0.75 m) was entered before the last few seconds. A boundary followed
    /// onward keeps reaching new ground; a lap round the same obstacle does not, even when
    /// it runs a few decimetres beside the last one.
    fn visit(&mut self, x: f64, y: f64, now: Stamp) -> bool {
        if !(x.is_finite() && y.is_finite()) {
            return false;
        }
        if self.cells.len() >= Self::MAX_CELLS {
            self.cells.clear();
        }
        let cell = |v: f64| {
            (v / Self::CELL_M)
                .floor()
                .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
        };
        let (cx, cy) = (cell(x), cell(y));
        let recent = std::time::Duration::from_secs_f64(Self::RECENT_S);
        let been_before = (-1..=1).any(|dx| {
            (-1..=1).any(|dy| {
                self.cells
                    .get(&(cx.saturating_add(dx), cy.saturating_add(dy)))
                    .is_some_and(|&t| now.saturating_duration_since(t) > recent)
            })
        });
        self.cells.entry((cx, cy)).or_insert(now);
        !been_before
    }

    fn clear(&mut self) {
        self.cells.clear();
    }
}

/// What a behaviour wants, before the safety layer and shaping.
#[derive(Debug, Clone)]
struct Desire {
    v: f64,
    w: f64,
    behaviour: Behaviour,
    reason: String,
}

impl Desire {
    fn stop(behaviour: Behaviour, reason: impl Into<String>) -> Self {
        Self {
            v: 0.0,
            w: 0.0,
            behaviour,
            reason: reason.into(),
        }
    }

    fn is_stop(&self) -> bool {
        self.v.abs() < V_EPS && self.w.abs() < W_EPS
    }
}

/// The goal as the behaviours see it this step.
#[derive(Debug, Clone, Copy)]
struct GoalView {
    relative: f64,
    distance: Option<f64>,
    waypoint: usize,
}

#[derive(Debug, Clone, Copy)]
struct LastSeek {
    relative: f64,
    theta: f64,
    at: Stamp,
    waypoint: usize,
}

#[derive(Debug, Clone, Copy)]
struct Progress {
    waypoint: usize,
    best: f64,
    best_at: Stamp,
}

/// Whether `scan` looked through the point `p` (robot frame at the scan): the beams on
/// either side of its direction reached at least as far (or had no echo within range). A
/// point in the blind sector, beyond the range or hidden behind something closer was not
/// seen through, and stays remembered.
fn seen_through(scan: &Scan, laser: Point, p: Point) -> bool {
    const SAME_SURFACE_M: f64 = 0.05;
    let n = scan.ranges_m.len();
    let step = scan.angle_step.0;
    if n < 3 || !step.is_finite() || step == 0.0 || !p.is_finite() {
        return false;
    }
    let (dx, dy) = (p.x - laser.x, p.y - laser.y);
    let free_range = finite_or(scan.max_range.0, 4.0) * 0.95;
    let d2 = dx * dx + dy * dy;
    if d2.is_nan() || d2 >= free_range * free_range {
        return false;
    }
    let d = d2.sqrt();
    let mut a = fast_atan2(dy, dx) - scan.angle_min.0;
    // Bring the direction into the scan's angular range where possible.
    let span = step * (n - 1) as f64;
    let tau = std::f64::consts::TAU;
    if span > 0.0 && a < 0.0 {
        a += tau;
    } else if span < 0.0 && a > 0.0 {
        a -= tau;
    }
    let f = a / step;
    if !(f >= 1.0 && f <= (n - 2) as f64) {
        return false;
    }
    let (i0, i1) = (f.floor() as usize, f.ceil() as usize);
    let reach = |i: usize| match scan.hit(i) {
        Some(r) => r.0,
        None => free_range,
    };
    reach(i0).min(reach(i1)) >= d - SAME_SURFACE_M
}

/// Where a scan's beams point: cos/sin per beam, recomputed only when the geometry changes.
#[derive(Debug, Clone, Default)]
struct BeamTrig {
    key: (u64, u64, usize),
    table: Vec<(f64, f64)>,
}

impl BeamTrig {
    fn update(&mut self, scan: &Scan) -> &[(f64, f64)] {
        let key = (
            scan.angle_min.0.to_bits(),
            scan.angle_step.0.to_bits(),
            scan.ranges_m.len(),
        );
        if key != self.key || self.table.len() != scan.ranges_m.len() {
            self.key = key;
            self.table.clear();
            self.table.extend((0..scan.ranges_m.len()).map(|i| {
                let (s, c) = scan.angle(i).0.sin_cos();
                (c, s)
            }));
        }
        &self.table
    }
}

/// The arbiter core. One per robot; call [`Arbiter::step`] on every new avoidance output and
/// on a periodic tick.
#[derive(Debug, Clone)]
pub struct Arbiter {
    config: Config,
    footprint: Footprint,
    shaper: Shaper,
    odom: Odometry,
    memory: PointMemory,
    checker: SweepChecker,
    points: Vec<Point>,
    trig: BeamTrig,
    remembered_scan: Option<Stamp>,
    /// The previous scan's hits in the odometry frame, and when it was taken.
    previous_scan: Vec<Point>,
    previous_scan_seen: Option<(Stamp, f64)>,
    /// Recent scans as (stamp, heading, travelled), for knowing whether the rear was seen.
    views: std::collections::VecDeque<(Stamp, f64, f64)>,
    /// Index in `points` where the remembered (blind-sector) points begin.
    memory_from: usize,
    last_step: Option<Stamp>,
    last_avoidance: Option<Stamp>,
    handover: Handover,
    handover_since: Option<Stamp>,
    committed: Option<Turn>,
    refused: Option<(Turn, Stamp)>,
    gamma_hint: Option<Turn>,
    last_seek: Option<LastSeek>,
    progress: Option<Progress>,
    escape: Option<EscapeState>,
    failed_escapes: u32,
    gave_up: bool,
    backoff: Option<BackoffEpisode>,
    visited: Visited,
    /// How the robot is estimated to move (linear, angular): the commands sent, followed at
    /// the robot's acceleration limits. A stop is sent at once, but the wheels take a while
    /// to get there; what they still turn is what `check` must see.
    moving: (f64, f64),
    /// The motion a new command starts from: the faster of `moving` and the last command
    /// sent (see `check`).
    previous_sent: (f64, f64),
    /// While an escape has the goal behind (beyond ±90°): the side it lay on when it went
    /// there, so the boundary sweep keeps starting on that side (see `follow_boundary`).
    goal_behind_side: Option<f64>,
}

/// One back-off episode: the path backed since it began, so that `backoff_max_m` bounds
/// the episode even when forward steps in between (creeping, a command that passes)
/// bring the robot back to where it started. It ends only on real progress: the robot
/// got clear of the spot, or went a while without backing.
#[derive(Debug, Clone, Copy)]
struct BackoffEpisode {
    start: Pose,
    backed: f64,
    /// `odom.travelled()` when the last command was decided.
    mark: f64,
    /// Whether that command was a back-off (what it drove counts as backed).
    backing: bool,
    last_backoff: Stamp,
}

impl Arbiter {
    pub fn new(config: &Config) -> Self {
        Self {
            config: config.clone(),
            footprint: Footprint::from_config(&config.robot),
            shaper: Shaper::new(),
            odom: Odometry::new(),
            memory: PointMemory::new(),
            checker: SweepChecker::new(),
            points: Vec::with_capacity(512),
            trig: BeamTrig::default(),
            remembered_scan: None,
            previous_scan: Vec::with_capacity(512),
            previous_scan_seen: None,
            memory_from: 0,
            views: std::collections::VecDeque::with_capacity(VIEWS_MAX + 1),
            last_step: None,
            last_avoidance: None,
            handover: Handover::GoalSeeking,
            handover_since: None,
            committed: None,
            refused: None,
            gamma_hint: None,
            last_seek: None,
            progress: None,
            escape: None,
            failed_escapes: 0,
            gave_up: false,
            backoff: None,
            visited: Visited::default(),
            moving: (0.0, 0.0),
            previous_sent: (0.0, 0.0),
            goal_behind_side: None,
        }
    }

    /// Takes a new configuration (live changes from the GUI). Switching `nav.mode` forgets
    /// the state of the issue-8 layers.
    pub fn set_config(&mut self, config: &Config) {
        if config.nav.mode != self.config.nav.mode {
            self.escape = None;
            self.progress = None;
            self.visited.clear();
            self.failed_escapes = 0;
            self.gave_up = false;
            self.committed = None;
            self.refused = None;
            self.backoff = None;
            self.handover = Handover::GoalSeeking;
        }
        self.config = config.clone();
        self.footprint = Footprint::from_config(&config.robot);
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The footprint the safety layer checks.
    pub fn footprint(&self) -> Footprint {
        self.footprint
    }

    /// The dead-reckoned pose in the odometry frame.
    pub fn pose(&self) -> Pose {
        self.odom.pose()
    }

    /// The obstacle points (robot frame) the last step decided on: scan, ultrasonic and the
    /// remembered points in the blind sector. Empty in `nav.mode = "seed"`.
    pub fn obstacles(&self) -> &[Point] {
        &self.points
    }

    /// How many points the memory holds.
    pub fn remembered(&self) -> usize {
        self.memory.len()
    }

    /// The escape in progress, if any.
    pub fn escape(&self) -> Option<EscapeState> {
        self.escape
    }

    /// Escapes that failed for the current waypoint.
    pub fn failed_escapes(&self) -> u32 {
        self.failed_escapes
    }

    /// The current handover state.
    pub fn handover(&self) -> Handover {
        self.handover
    }

    /// The time the safety layer assumes a command stays in force before the next decision
    /// can change it: one scan period plus the configured latency, s.
    pub fn reaction_time_s(&self) -> f64 {
        finite_or(self.config.arbiter.scan_period_s, 1.0 / 15.0).max(0.0)
            + finite_or(self.config.safety.latency_s, 0.0).max(0.0)
    }

    /// The sweep the safety layer checks for the command `(v, ω)`: reaction time at that
    /// command, then braking to a stop on the same curvature.
    pub fn horizon(&self, v: f64, w: f64) -> Sweep {
        Sweep::of_command(
            v,
            w,
            self.reaction_time_s(),
            self.config.robot.max_decel_mps2,
            self.angular_accel(),
        )
    }

    /// The robot's angular acceleration limit, rad/s²: how fast a turn builds up and brakes,
    /// for the sweeps and the motion estimate.
    fn angular_accel(&self) -> f64 {
        finite_or(self.config.robot.max_angular_accel_dps2, 90.0)
            .to_radians()
            .max(1e-3)
    }

    /// Checks `(v, ω)` against `points` (robot frame) as the safety layer does.
    pub fn check_motion(&mut self, points: &[Point], v: f64, w: f64) -> SweepResult {
        let sweep = self.horizon(v, w);
        let fp = self.footprint;
        self.checker
            .check(points, &fp, self.config.safety.margin_m, sweep)
    }

    /// Decides one drive command. Never panics, whatever the inputs.
    pub fn step(&mut self, inputs: &ArbiterInputs, now: Stamp) -> (DriveCommand, DecisionTrace) {
        let dt = self
            .last_step
            .map(|t| now.saturating_duration_since(t).as_secs_f64())
            .unwrap_or(0.0)
            .min(1.0);
        self.last_step = Some(now);
        let full = self.config.nav.mode == NavMode::Full;

        let (v0, w0) = self.shaper.last();
        let compass = if self.config.safety.compass_odometry {
            self.fresh_sensors(inputs, now)
                .and_then(|s| s.heading)
                .map(|h| -h.magnetic_deg.to_radians())
        } else {
            None
        };
        self.odom.advance(now, v0, w0, dt, compass);
        let (mv, mw) = self.moving;
        let decel = finite_or(self.config.robot.max_decel_mps2, 1.0).max(1e-3);
        self.moving = (
            approach(mv, v0, decel * dt),
            approach(mw, w0, self.angular_accel() * dt),
        );
        if full {
            self.perceive(inputs, now);
        } else {
            self.points.clear();
        }

        let desire = self.decide(inputs, now, full);
        let (shaped, behaviour, reason) = self.actuate(desire, now, full);

        let stamp = match inputs.avoidance {
            Some(a) if self.last_avoidance != Some(a.stamp) => {
                self.last_avoidance = Some(a.stamp);
                a.stamp
            }
            _ => now,
        };
        let cmd = DriveCommand {
            stamp,
            linear: MetersPerSecond(shaped.linear),
            angular: RadiansPerSecond(shaped.angular),
            left: MetersPerSecond(shaped.left),
            right: MetersPerSecond(shaped.right),
            behaviour,
        };
        let trace = DecisionTrace {
            stamp: now,
            behaviour,
            reason,
        };
        (cmd, trace)
    }

    // -----------------------------------------------------------------------------------------
    // perception

    fn fresh_sensors<'a>(&self, inputs: &'a ArbiterInputs, now: Stamp) -> Option<&'a Sensors> {
        let limit = finite_or(self.config.arbiter.stale_link_s, 0.5);
        inputs
            .sensors
            .as_ref()
            .filter(|s| now.saturating_duration_since(s.stamp).as_secs_f64() <= limit)
    }

    /// Collects the obstacle points of this step in the current robot frame: the latest
    /// scan (moved by the odometry since it was taken), the ultrasonic ranges, and the
    /// remembered points in what the scanner cannot see. On a new scan, the memory forgets
    /// what the scan can see and takes what the previous scan saw that is now out of view.
    fn perceive(&mut self, inputs: &ArbiterInputs, now: Stamp) {
        self.points.clear();
        let cur = self.odom.pose();
        let cur_inv = cur.inverse().transform();
        let memory_s = finite_or(self.config.safety.memory_s, 0.0).clamp(0.0, 3600.0);
        let memory_on = memory_s > 0.0;
        let laser = Point::new(
            finite_or(self.config.robot.laser_x_m, 0.0),
            finite_or(self.config.robot.laser_y_m, 0.0),
        );
        if let Some(scan) = inputs.scan.as_deref() {
            let at = self.odom.pose_at(scan.stamp);
            // Scan frame to the current robot frame: the robot may have moved since.
            let rel = cur.inverse().compose(at).transform();
            let to_odom = at.transform();
            let new_scan = self.remembered_scan != Some(scan.stamp);
            if new_scan && memory_on {
                self.remembered_scan = Some(scan.stamp);
                let at_inv = at.inverse().transform();
                let keep = Duration::from_secs_f64(memory_s);
                let in_view = |p: Point| seen_through(scan, laser, at_inv.apply(p));
                let travelled = self.odom.travelled();
                self.memory.retain(|m| {
                    PointMemory::trusted(m, scan.stamp, keep, travelled) && !in_view(m.point)
                });
                if let Some((seen, at_travelled)) = self.previous_scan_seen {
                    for &p in &self.previous_scan {
                        if !in_view(p) {
                            self.memory.insert(p, seen, at_travelled);
                        }
                    }
                }
                self.previous_scan.clear();
                self.previous_scan_seen = Some((scan.stamp, self.odom.travelled()));
                self.views
                    .push_back((scan.stamp, at.theta, self.odom.travelled()));
                if self.views.len() > VIEWS_MAX {
                    self.views.pop_front();
                }
            }
            let table = self.trig.update(scan);
            for (&r, &(c, s)) in scan.ranges_m.iter().zip(table) {
                let r = f64::from(r);
                if r.is_nan() || r <= 0.0 || !r.is_finite() || r > RELEVANT_M.max(REMEMBER_M) {
                    continue;
                }
                let p = Point::new(laser.x + r * c, laser.y + r * s);
                if r < RELEVANT_M {
                    self.points.push(rel.apply(p));
                }
                if new_scan && memory_on && r < REMEMBER_M {
                    self.previous_scan.push(to_odom.apply(p));
                }
            }
        }
        if let Some(s) = self.fresh_sensors(inputs, now) {
            self.push_ultrasonic(&s.ultrasonic);
        }
        self.memory_from = self.points.len();
        if memory_on {
            for m in self.memory.iter() {
                let p = cur_inv.apply(m.point);
                if p.is_finite() && p.norm_sq() <= RELEVANT_M * RELEVANT_M {
                    self.points.push(p);
                }
            }
        } else {
            self.memory.clear();
        }
    }

    fn push_ultrasonic(&mut self, us: &Ultrasonic) {
        let ux = finite_or(self.config.robot.ultrasonic_x_m, 0.0);
        for (range, axis) in us.ranges.iter().zip(Ultrasonic::AXES_DEG) {
            let Some(r) = range.map(|m| m.0).filter(|r| r.is_finite() && *r > 0.0) else {
                continue;
            };
            if r > RELEVANT_M {
                continue;
            }
            let axis = axis.to_radians();
            for da in [-ULTRASONIC_HALF_CONE, 0.0, ULTRASONIC_HALF_CONE] {
                let (s, c) = (axis + da).sin_cos();
                self.points.push(Point::new(ux + r * c, r * s));
            }
        }
    }

    // -----------------------------------------------------------------------------------------
    // behaviours

    /// Why the inputs are not fit to drive on, if they are not.
    fn stale_reason(&self, inputs: &ArbiterInputs, now: Stamp) -> Option<String> {
        let a = &self.config.arbiter;
        let scan_limit = finite_or(a.stale_scan_periods, 3.0).max(0.0)
            * finite_or(a.scan_period_s, 1.0 / 15.0).max(0.0);
        let Some(scan) = inputs.scan.as_deref() else {
            return Some("no scan yet".into());
        };
        let age = scan.age(now).as_secs_f64();
        if age > scan_limit {
            return Some(format!("scan {age:.2} s old (limit {scan_limit:.2} s)"));
        }
        if inputs.laser != LinkState::Connected {
            return Some(format!("laser {:?}", inputs.laser).to_lowercase());
        }
        if inputs.link != LinkState::Connected {
            return Some(format!("ARM link {:?}", inputs.link).to_lowercase());
        }
        let link_limit = finite_or(a.stale_link_s, 0.5);
        match inputs.sensors.as_ref() {
            None => return Some("no sensor frame from the ARM board yet".into()),
            Some(s) => {
                let age = now.saturating_duration_since(s.stamp).as_secs_f64();
                if age > link_limit {
                    return Some(format!(
                        "sensor frame {age:.2} s old (limit {link_limit:.2} s)"
                    ));
                }
            }
        }
        match inputs.avoidance {
            None => Some("no avoidance output yet".into()),
            Some(av) => {
                let age = now.saturating_duration_since(av.stamp).as_secs_f64();
                if age > scan_limit {
                    Some(format!(
                        "avoidance output {age:.2} s old (limit {scan_limit:.2} s)"
                    ))
                } else if !av.gamma.0.is_finite() || !av.speed.0.is_finite() {
                    Some("avoidance output is not finite".into())
                } else {
                    None
                }
            }
        }
    }

    /// A higher layer holds the robot: the no-progress clock does not run.
    fn pause(&mut self, now: Stamp) {
        if let Some(p) = self.progress.as_mut() {
            p.best_at = now;
        }
    }

    fn decide(&mut self, inputs: &ArbiterInputs, now: Stamp, full: bool) -> Desire {
        if inputs.estop.engaged {
            self.pause(now);
            return Desire::stop(Behaviour::EmergencyStop, "emergency stop engaged");
        }
        if let Some(reason) = self.stale_reason(inputs, now) {
            self.pause(now);
            return Desire::stop(Behaviour::SafetyStop, reason);
        }
        let Some(av) = inputs.avoidance else {
            return Desire::stop(Behaviour::SafetyStop, "no avoidance output yet");
        };
        self.gamma_hint = if av.gamma.0 > 0.0 {
            Some(Turn::Left)
        } else if av.gamma.0 < 0.0 {
            Some(Turn::Right)
        } else {
            None
        };
        let theta = self.odom.pose().theta;
        let goal = match &inputs.goal.state {
            GoalState::Reached => {
                self.pause(now);
                return Desire::stop(Behaviour::GoalReached, "goal reached");
            }
            GoalState::Idle => {
                self.pause(now);
                return Desire::stop(Behaviour::Idle, "no goal set");
            }
            GoalState::Seeking {
                waypoint,
                relative,
                distance,
                ..
            } if relative.0.is_finite() => {
                let mut rel = relative.0;
                if full {
                    // The direction was computed with the heading at its stamp; the robot
                    // has turned since.
                    let then = self.odom.pose_at(inputs.goal.stamp).theta;
                    rel = wrap_pi(rel - wrap_pi(theta - then));
                }
                self.last_seek = Some(LastSeek {
                    relative: rel,
                    theta,
                    at: now,
                    waypoint: *waypoint,
                });
                GoalView {
                    relative: rel,
                    distance: Some(distance.0).filter(|d| d.is_finite() && *d >= 0.0),
                    waypoint: *waypoint,
                }
            }
            GoalState::NoFix { .. } | GoalState::Seeking { .. } => {
                match (self.config.arbiter.no_fix, self.last_seek) {
                    (NoFixPolicy::KeepHeading, Some(last))
                        if now.saturating_duration_since(last.at).as_secs_f64()
                            <= finite_or(self.config.arbiter.no_fix_timeout_s, 0.0) =>
                    {
                        self.pause(now);
                        let rel = wrap_pi(last.relative - wrap_pi(theta - last.theta));
                        let d = self.motion_behaviours(
                            &av,
                            GoalView {
                                relative: rel,
                                distance: None,
                                waypoint: last.waypoint,
                            },
                            now,
                            full,
                        );
                        return Desire {
                            behaviour: Behaviour::NoFix,
                            reason: format!(
                                "no trusted fix: keeping the last heading; {}",
                                d.reason
                            ),
                            ..d
                        };
                    }
                    (NoFixPolicy::KeepHeading, Some(_)) => {
                        self.pause(now);
                        return Desire::stop(
                            Behaviour::NoFix,
                            format!(
                                "no trusted fix for more than {} s: stopped",
                                self.config.arbiter.no_fix_timeout_s
                            ),
                        );
                    }
                    _ => {
                        self.pause(now);
                        return Desire::stop(Behaviour::NoFix, "no trusted fix: stopped");
                    }
                }
            }
        };
        if full && self.config.safety.escape {
            if let Some(d) = self.escape_layer(&av, goal, now) {
                return d;
            }
        } else {
            self.escape = None;
        }
        self.motion_behaviours(&av, goal, now, full)
    }

    /// Collision avoidance over goal seeking (the seed's subsumption), with the handover
    /// hysteresis and the committed turn in full mode.
    fn motion_behaviours(
        &mut self,
        av: &Avoidance,
        goal: GoalView,
        now: Stamp,
        full: bool,
    ) -> Desire {
        let gamma = av.gamma.0;
        let turn_rate = finite_or(self.config.speed.turn_rate_dps, 45.0)
            .abs()
            .to_radians();
        let max_turn = finite_or(self.config.robot.max_turn_rate_dps, 90.0)
            .abs()
            .to_radians();
        let street = finite_or(av.speed.0, 0.0).max(0.0);
        let hysteresis = full && self.config.safety.hysteresis;
        let avoiding = if hysteresis {
            self.update_handover(av, now)
        } else {
            self.committed = None;
            av.rotate.is_some()
                || gamma.abs().to_degrees() >= self.config.arbiter.goal_gamma_threshold_deg
        };
        if let Some(t) = av.rotate {
            // The seed's street is a rectangle from the laser that also counts points beside
            // the robot; when the footprint itself has a clear way along γ, go through slowly
            // instead of turning on the spot (turning is what goes wrong next to posts).
            if full && self.config.safety.footprint_check {
                let w = clamp_abs(
                    finite_or(self.config.arbiter.avoid_turn_gain, 2.0) * gamma,
                    max_turn,
                );
                let v = finite_or(self.config.speed.v_max_mps, 0.5).max(0.0) * THROUGH_SPEED;
                if v > V_MIN && self.way_through(v, w) {
                    return Desire {
                        v,
                        w,
                        behaviour: Behaviour::Avoidance,
                        reason: format!(
                            "street blocked, but the footprint has {THROUGH_LOOK_M} m clear along γ = {:.1}°: going through",
                            gamma.to_degrees()
                        ),
                    };
                }
            }
            let t = if hysteresis {
                *self.committed.get_or_insert(t)
            } else {
                t
            };
            let dto = av
                .dto
                .map(|d| format!("{:.2} m", d.0))
                .unwrap_or_else(|| "?".into());
            return Desire {
                v: 0.0,
                w: t.sign() * turn_rate,
                behaviour: Behaviour::Avoidance,
                reason: format!("street blocked at {dto}: rotating {}", turn_name(t)),
            };
        }
        if avoiding {
            return Desire {
                v: street,
                w: clamp_abs(
                    finite_or(self.config.arbiter.avoid_turn_gain, 2.0) * gamma,
                    max_turn,
                ),
                behaviour: Behaviour::Avoidance,
                reason: format!(
                    "avoiding: γ = {:.1}°, street speed {street:.2} m/s",
                    gamma.to_degrees()
                ),
            };
        }
        let rel = goal.relative;
        let mut w = clamp_abs(
            finite_or(self.config.arbiter.goal_turn_gain, 1.5) * rel,
            max_turn,
        );
        let mut v = street;
        let mut reason = String::with_capacity(64);
        let _ = write!(reason, "goal {:.1}°", rel.to_degrees());
        if let Some(d) = goal.distance {
            let _ = write!(reason, " at {d:.1} m");
        }
        if full {
            // Turning toward a goal far to the side is done mostly in place.
            v *= rel.cos().max(0.0);
            let hold = finite_or(self.config.safety.min_dwell_s, 1.0).max(0.5);
            if let Some((side, at)) = self.refused
                && now.saturating_duration_since(at).as_secs_f64() < hold
                && w.abs() > W_EPS
                && w.signum() == side.sign()
            {
                {
                    // Never turn back into what the safety layer just refused.
                    w = clamp_abs(
                        finite_or(self.config.arbiter.avoid_turn_gain, 2.0) * gamma,
                        max_turn,
                    );
                    if w.signum() == side.sign() {
                        w = 0.0;
                    }
                    v = street;
                    let _ = write!(
                        reason,
                        "; not turning {}: just refused there",
                        turn_name(side)
                    );
                }
            }
        }
        Desire {
            v,
            w,
            behaviour: Behaviour::GoalSeeking,
            reason,
        }
    }

    /// Whether the arc of `(v, ω)` is free for the footprint over [`THROUGH_LOOK_M`].
    fn way_through(&mut self, v: f64, w: f64) -> bool {
        let s = THROUGH_LOOK_M;
        let sweep = Sweep {
            s,
            theta: w / v * s,
        };
        self.check_sweep(sweep).is_free()
    }

    /// Enter avoidance above `enter_avoid_deg` (or when the street is blocked); return to goal
    /// seeking only below `leave_avoid_deg`, with the street free, after `min_dwell_s`.
    fn update_handover(&mut self, av: &Avoidance, now: Stamp) -> bool {
        let g = av.gamma.0.abs().to_degrees();
        let s = &self.config.safety;
        match self.handover {
            Handover::GoalSeeking => {
                if av.rotate.is_some() || g > s.enter_avoid_deg {
                    self.handover = Handover::Avoiding;
                    self.handover_since = Some(now);
                }
            }
            Handover::Avoiding => {
                let dwelt = self
                    .handover_since
                    .map(|t| now.saturating_duration_since(t).as_secs_f64())
                    .unwrap_or(f64::INFINITY);
                if av.rotate.is_none()
                    && g < s.leave_avoid_deg
                    && dwelt >= finite_or(s.min_dwell_s, 0.0)
                {
                    self.handover = Handover::GoalSeeking;
                    self.handover_since = Some(now);
                    self.committed = None;
                }
            }
        }
        self.handover == Handover::Avoiding
    }

    // -----------------------------------------------------------------------------------------
    // pocket escape

    fn escape_layer(&mut self, av: &Avoidance, goal: GoalView, now: Stamp) -> Option<Desire> {
        let d = goal.distance?;
        let s = self.config.safety.clone();
        let progress = match self.progress {
            Some(p) if p.waypoint == goal.waypoint => p,
            _ => {
                self.escape = None;
                self.failed_escapes = 0;
                self.gave_up = false;
                self.visited.clear();
                Progress {
                    waypoint: goal.waypoint,
                    best: d,
                    best_at: now,
                }
            }
        };
        let mut progress = progress;
        if d < progress.best - finite_or(s.progress_m, 1.0).max(0.0) {
            progress.best = d;
            progress.best_at = now;
        }
        self.progress = Some(progress);
        if self.gave_up {
            return Some(Desire::stop(
                Behaviour::Escape,
                format!(
                    "stopped: {} escapes failed, no way toward the goal found",
                    self.failed_escapes
                ),
            ));
        }
        let pose = self.odom.pose();
        let new_ground = self.visited.visit(pose.x, pose.y, now);
        if let Some(mut esc) = self.escape {
            if new_ground {
                esc.last_new_ground = now;
                self.escape = Some(esc);
            }
            let look = LEAVE_LOOK_M.min(d);
            let hw = self.corridor_half_width();
            let goal_free = corridor_clearance(&self.points, goal.relative, hw, look) >= look;
            if goal_free && d < esc.enter_distance - LEAVE_GAIN_M {
                self.escape = None;
                if let Some(p) = self.progress.as_mut() {
                    p.best = d;
                    p.best_at = now;
                }
                return None;
            }
            let timeout = finite_or(s.escape_timeout_s, 30.0);
            if now
                .saturating_duration_since(esc.last_new_ground)
                .as_secs_f64()
                > timeout
                || now.saturating_duration_since(esc.started).as_secs_f64()
                    > ESCAPE_CAP_TIMEOUTS * timeout
            {
                self.failed_escapes += 1;
                if self.failed_escapes >= s.max_escapes {
                    self.gave_up = true;
                    self.escape = None;
                    return Some(Desire::stop(
                        Behaviour::Escape,
                        format!("stopped: {} escapes failed", self.failed_escapes),
                    ));
                }
                esc = EscapeState {
                    side: flip(esc.side),
                    started: now,
                    last_new_ground: now,
                    enter_distance: esc.enter_distance.min(d),
                };
                self.goal_behind_side = None;
                self.escape = Some(esc);
            }
            return Some(self.follow_boundary(esc, av, goal, d));
        }
        let stuck_for = now
            .saturating_duration_since(progress.best_at)
            .as_secs_f64();
        if stuck_for > finite_or(s.no_progress_s, 8.0) {
            if self.failed_escapes >= s.max_escapes {
                self.gave_up = true;
                return Some(Desire::stop(
                    Behaviour::Escape,
                    format!(
                        "stopped: no progress for {stuck_for:.0} s and {} escapes failed",
                        self.failed_escapes
                    ),
                ));
            }
            let side = self.choose_escape_side(goal.relative);
            let esc = EscapeState {
                side,
                started: now,
                last_new_ground: now,
                enter_distance: d,
            };
            self.goal_behind_side = None;
            self.escape = Some(esc);
            return Some(self.follow_boundary(esc, av, goal, d));
        }
        None
    }

    fn corridor_half_width(&self) -> f64 {
        self.footprint
            .half_width
            .max(self.footprint.half_length * 0.8)
            + finite_or(self.config.safety.margin_m, 0.05).max(0.0)
            + 0.03
    }

    /// The first free direction, sweeping from the goal direction (clamped to the side of
    /// the followed obstacle, ±90°) toward the committed side: `Left` sweeps
    /// counter-clockwise and so keeps the obstacle on the right. Next to a wall this hugs
    /// the wall; where nothing is in the way it heads for the goal, so an escape in open
    /// ground does not circle.
    fn first_free_direction(&self, side: Turn, goal_rel: f64) -> Option<f64> {
        let hw = self.corridor_half_width();
        let look = FOLLOW_LOOK_M + (self.footprint.center_x + self.footprint.half_length).max(0.0);
        let quarter = std::f64::consts::FRAC_PI_2;
        let start = if goal_rel.is_finite() {
            goal_rel.clamp(-quarter, quarter)
        } else {
            -side.sign() * quarter
        };
        (0..=27).find_map(|k| {
            let phi = wrap_pi(start + side.sign() * (10.0 * k as f64).to_radians());
            (corridor_clearance(&self.points, phi, hw, look) >= look).then_some(phi)
        })
    }

    fn choose_escape_side(&self, goal_rel: f64) -> Turn {
        let cost = |side| {
            self.first_free_direction(side, goal_rel)
                .map_or(f64::INFINITY, |phi| wrap_pi(phi - goal_rel).abs())
        };
        if cost(Turn::Right) < cost(Turn::Left) {
            Turn::Right
        } else {
            Turn::Left
        }
    }

    fn follow_boundary(
        &mut self,
        esc: EscapeState,
        av: &Avoidance,
        goal: GoalView,
        d: f64,
    ) -> Desire {
        let turn_rate = finite_or(self.config.speed.turn_rate_dps, 45.0)
            .abs()
            .to_radians();
        let max_turn = finite_or(self.config.robot.max_turn_rate_dps, 90.0)
            .abs()
            .to_radians();
        self.committed = Some(esc.side);
        let header = format!(
            "escaping (keeping {} of the obstacle, {} failed), entered at {:.1} m, now {d:.1} m, goal {:.0}°",
            turn_name(esc.side),
            self.failed_escapes,
            esc.enter_distance,
            goal.relative.to_degrees()
        );
        // With the goal behind, the sweep starts at ±90° on the goal's side. Near ±180° that
        // side flips with every few degrees of heading (or GPS noise), and each flip turned
        // the robot from the wall it followed back into the pocket it was leaving; so the
        // side is kept from when the goal went behind until it comes in front again.
        let quarter = std::f64::consts::FRAC_PI_2;
        let sweep_from = if goal.relative.is_finite() && goal.relative.abs() > quarter {
            let now_side = goal.relative.signum();
            let side = match self.goal_behind_side {
                // Crossing over behind (within ±BEHIND_HYSTERESIS of 180°) keeps the side.
                Some(s)
                    if s != now_side
                        && goal.relative.abs() > std::f64::consts::PI - BEHIND_HYSTERESIS_RAD =>
                {
                    s
                }
                _ => now_side,
            };
            self.goal_behind_side = Some(side);
            side * quarter
        } else {
            self.goal_behind_side = None;
            goal.relative
        };
        match self.first_free_direction(esc.side, sweep_from) {
            Some(phi) if phi.abs() > FOLLOW_TURN_RAD => Desire {
                v: 0.0,
                w: phi.signum() * turn_rate,
                behaviour: Behaviour::Escape,
                reason: format!("{header}: turning to free {:.0}°", phi.to_degrees()),
            },
            Some(phi) => {
                let v_max = finite_or(self.config.speed.v_max_mps, 0.5).max(0.0) * ESCAPE_SPEED;
                let street = finite_or(av.speed.0, 0.0).max(0.0);
                let v = v_max.min(street.max(0.5 * v_max)) * phi.cos();
                Desire {
                    v,
                    w: clamp_abs(
                        finite_or(self.config.arbiter.goal_turn_gain, 1.5) * phi,
                        max_turn,
                    ),
                    behaviour: Behaviour::Escape,
                    reason: format!("{header}: following free {:.0}°", phi.to_degrees()),
                }
            }
            None => Desire {
                v: 0.0,
                w: esc.side.sign() * turn_rate,
                behaviour: Behaviour::Escape,
                reason: format!("{header}: no free direction, turning"),
            },
        }
    }

    // -----------------------------------------------------------------------------------------
    // safety layer and shaping

    fn actuate(&mut self, desire: Desire, now: Stamp, full: bool) -> (Shaped, Behaviour, String) {
        let (sv, sw) = self.shaper.last();
        let (mv, mw) = self.moving;
        let faster = |sent: f64, est: f64| {
            if sent * est > 0.0 && sent.abs() > est.abs() {
                sent
            } else {
                est
            }
        };
        self.previous_sent = (faster(sv, mv), faster(sw, mw));
        if desire.is_stop() {
            if !matches!(desire.behaviour, Behaviour::BoxedIn) {
                self.backoff = None;
            }
            return (self.shaper.stop(now), desire.behaviour, desire.reason);
        }
        let guard_on = full && self.config.safety.footprint_check;
        self.account_backoff(now);
        let mut desire = desire;
        let mut urgent = false;
        if guard_on {
            let (guarded, changed) = self.guard(desire, now);
            desire = guarded;
            urgent = changed;
            if desire.is_stop() {
                return (self.shaper.stop(now), desire.behaviour, desire.reason);
            }
        } else {
            self.backoff = None;
        }
        let robot = self.config.robot.clone();
        let shaped = self.shaper.shape(desire.v, desire.w, now, urgent, &robot);
        if !guard_on {
            return (shaped, desire.behaviour, desire.reason);
        }
        // What is actually sent is checked again: rate limits change the arc.
        if let Some((v, w)) = self.limit_motion(shaped.linear, shaped.angular) {
            if v == shaped.linear && w == shaped.angular {
                return (shaped, desire.behaviour, desire.reason);
            }
            let out = mix(v, w, &robot);
            self.shaper.set_last(out.linear, out.angular);
            let mut reason = desire.reason;
            reason.push_str("; shaped command limited by the footprint check");
            return (out, Behaviour::Safety, reason);
        }
        let mut reason = desire.reason;
        reason.push_str("; shaped command would touch an obstacle: stopped");
        (self.shaper.stop(now), Behaviour::Safety, reason)
    }

    fn check(&mut self, v: f64, w: f64) -> SweepResult {
        let sweep = self.horizon(v, w);
        let r = self.check_sweep(sweep);
        if !r.is_free() {
            return r;
        }
        // Turning the other way now: the wheels first brake the old turn, and the robot
        // sweeps that arc before the new one starts (it moves on at about the faster of the
        // two speeds while it does). An in-place check misses the corner that goes forward
        // into a post while the turn unwinds.
        let (v0, w0) = self.previous_sent;
        if w0.is_finite() && w0 * w <= 0.0 && w0.abs() > W_EPS {
            let t_brake = w0.abs() / self.angular_accel();
            let v_on = if v0.is_finite() && v0 * v > 0.0 && v0.abs() > v.abs() {
                v0
            } else {
                v
            };
            let brake = Sweep {
                s: v_on * t_brake,
                theta: w0 * t_brake / 2.0,
            };
            if brake.theta.abs() > 0.02 {
                let b = self.check_sweep(brake);
                if !b.is_free() {
                    return b;
                }
            }
        }
        r
    }

    /// The command itself if it passes, or the same arc slowed down so that it does, or
    /// `None` when even that fails.
    fn limit_motion(&mut self, v: f64, w: f64) -> Option<(f64, f64)> {
        if v.abs() < V_EPS && w.abs() < W_EPS {
            return Some((0.0, 0.0));
        }
        let r = self.check(v, w);
        if r.is_free() {
            return Some((v, w));
        }
        if v.abs() < V_EPS {
            return None;
        }
        let sweep = self.horizon(v, w);
        let react = self.reaction_time_s();
        let decel = self.config.robot.max_decel_mps2;
        let mut v2 = speed_to_stop_within(r.free * sweep.s.abs(), react, decel).min(v.abs());
        for _ in 0..6 {
            if v2 < V_MIN {
                break;
            }
            let (vs, ws) = (v.signum() * v2, w * v2 / v.abs());
            if self.check(vs, ws).is_free() {
                return Some((vs, ws));
            }
            v2 *= 0.7;
        }
        None
    }

    /// The footprint safety layer: lets the desire through, limits it, turns the other way,
    /// backs away, or stops boxed in. Returns the new desire and whether it changed.
    fn guard(&mut self, d: Desire, now: Stamp) -> (Desire, bool) {
        if d.v.abs() < V_EPS {
            let dir = if d.w > 0.0 { Turn::Left } else { Turn::Right };
            let rate = d.w.abs();
            return self.guard_rotation(&d, dir, rate, now, "");
        }
        let r = self.check(d.v, d.w);
        if r.is_free() {
            return (d, false);
        }
        if let Some((v, w)) = self.limit_motion(d.v, d.w) {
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
        let rate = finite_or(self.config.speed.turn_rate_dps, 45.0)
            .abs()
            .to_radians();
        let preferred = if d.w > W_EPS {
            Turn::Left
        } else if d.w < -W_EPS {
            Turn::Right
        } else {
            self.committed.or(self.gamma_hint).unwrap_or(Turn::Left)
        };
        let context = format!("path blocked by {}; ", describe(r.blocker));
        let (out, _) = self.guard_rotation(&d, preferred, rate, now, &context);
        (out, true)
    }

    /// The sweep a rotation toward `dir` must have free to count as room to turn: at least
    /// [`ROOM_TO_TURN_RAD`], and never less than its own horizon.
    fn room_sweep(&self, dir: Turn, rate: f64) -> Sweep {
        let horizon = self.horizon(0.0, dir.sign() * rate.max(W_EPS));
        Sweep {
            s: 0.0,
            theta: dir.sign() * horizon.theta.abs().max(ROOM_TO_TURN_RAD),
        }
    }

    fn check_sweep(&mut self, sweep: Sweep) -> SweepResult {
        let fp = self.footprint;
        let margin = self.config.safety.margin_m;
        // Backing goes where the scanner cannot look: remembered points there were seen from
        // one side only, so keep the larger blind margin to them.
        let blind = if sweep.s < 0.0 {
            margin.max(self.config.safety.blind_margin_m)
        } else {
            margin
        };
        self.checker
            .check_split(&self.points, self.memory_from, &fp, margin, blind, sweep)
    }

    /// A rotation in place toward `dir`, as the layer allows it. A side counts as free only
    /// with room for a real turn, so that a post inside the corner circle (where neither
    /// side can turn far) makes the robot back away instead of swinging between the two
    /// limits.
    fn guard_rotation(
        &mut self,
        d: &Desire,
        dir: Turn,
        rate: f64,
        now: Stamp,
        context: &str,
    ) -> (Desire, bool) {
        let unchanged = d.v.abs() < V_EPS && d.w.abs() > W_EPS && d.w.signum() == dir.sign();
        // Something inside the circle the corners sweep: no full turn is possible on this
        // spot, and turning is what goes wrong next to posts. Back out of it first while the
        // way back is known.
        if let Some(p) = self.inside_turning_circle() {
            let why = format!("{context}{} inside the turning circle", describe(Some(p)));
            if let Some(back) = self.try_backoff(d, &why) {
                return (back, true);
            }
        }
        let room = self.room_sweep(dir, rate);
        let r = self.check_sweep(room);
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
            self.committed = Some(dir);
            let reason = format!("{}; {context}turning {} in place", d.reason, turn_name(dir));
            return (turn(dir, Behaviour::Safety, reason), true);
        }
        self.refused = Some((dir, now));
        let other = flip(dir);
        let room_other = self.room_sweep(other, rate);
        if self.check_sweep(room_other).is_free() {
            self.committed = Some(other);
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
        if let Some(back) = self.try_backoff(d, &why) {
            return (back, true);
        }
        // Nothing behind either: creep forward to make room, where the scanner can see, but
        // only before this episode backed at all: creeping forward into the spot just backed
        // out of is the back-off/creep ping-pong. Then the turn as far as it goes, the
        // boxed-in stop and the escape layer (which switches sides) take over.
        let creep = finite_or(self.config.safety.backoff_speed_mps, 0.0).abs();
        if creep > V_MIN && self.backed_so_far() < NOT_BACKED_M {
            for w in [0.0, BACKOFF_TURN * dir.sign(), -BACKOFF_TURN * dir.sign()] {
                let mut sweep = self.horizon(creep, w);
                let extra = (sweep.s.abs() + BACKOFF_LOOK_M) / sweep.s.abs().max(1e-6);
                sweep.s *= extra;
                sweep.theta *= extra;
                if self.check_sweep(sweep).is_free() {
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
            if self.check(0.0, side.sign() * rate).is_free() {
                let reason = format!(
                    "{}; {why}: turning {} as far as it goes",
                    d.reason,
                    turn_name(side)
                );
                return (turn(side, Behaviour::Safety, reason), true);
            }
        }
        let behind = self.behind_reason();
        (
            Desire::stop(Behaviour::BoxedIn, format!("boxed in: {why}; {behind}")),
            true,
        )
    }

    /// The nearest obstacle point inside the circle the footprint's corners sweep when
    /// turning in place (plus the margin), if any.
    fn inside_turning_circle(&self) -> Option<Point> {
        let r = self.footprint.reach() + finite_or(self.config.safety.margin_m, 0.0).max(0.0);
        let r2 = r * r;
        self.points
            .iter()
            .filter(|p| p.norm_sq() < r2 && !self.footprint.contains(**p))
            .min_by(|a, b| a.norm_sq().total_cmp(&b.norm_sq()))
            .copied()
    }

    /// Whether the region now behind the robot was in the scanner's view recently enough
    /// that the memory holds what is there: a scan within `memory_s` (or with hardly any
    /// driving since) taken facing so that the current rear lay well inside its field.
    fn rear_seen_recently(&self, now: Stamp) -> bool {
        let keep = finite_or(self.config.safety.memory_s, 0.0).clamp(0.0, 3600.0);
        if keep <= 0.0 {
            return false;
        }
        let keep = Duration::from_secs_f64(keep);
        let rear = self.odom.pose().theta + std::f64::consts::PI;
        let travelled = self.odom.travelled();
        self.views.iter().any(|v| {
            let age = now.saturating_duration_since(v.0);
            let fresh = age <= keep
                || (travelled - v.2 <= crate::memory::STILL_M
                    && age <= keep.saturating_mul(crate::memory::STILL_KEEP_FACTOR));
            fresh
                && travelled - v.2 <= REAR_VIEW_TRAVEL_M
                && wrap_pi(rear - v.1).abs() <= REAR_VIEW_RAD
        })
    }

    /// Books what the previous command drove against the back-off episode, and ends the
    /// episode on real progress: clear of its start by [`BACKOFF_CLEAR_M`] (beyond the
    /// budget itself), or [`BACKOFF_QUIET_S`] without backing.
    fn account_backoff(&mut self, now: Stamp) {
        let Some(ep) = self.backoff.as_mut() else {
            return;
        };
        let travelled = self.odom.travelled();
        if ep.backing {
            ep.backed += (travelled - ep.mark).max(0.0);
        }
        ep.mark = travelled;
        ep.backing = false;
        let pose = self.odom.pose();
        let away = (pose.x - ep.start.x).hypot(pose.y - ep.start.y);
        let clear = BACKOFF_CLEAR_M.max(finite_or(self.config.safety.backoff_max_m, 0.0) + 0.2);
        let quiet = now.saturating_duration_since(ep.last_backoff).as_secs_f64();
        if away > clear || quiet > BACKOFF_QUIET_S {
            self.backoff = None;
        }
    }

    /// The path backed in the current episode, m (0 when none is running).
    fn backed_so_far(&self) -> f64 {
        self.backoff.map_or(0.0, |ep| ep.backed)
    }

    /// Opens the episode (at the current pose) or extends it by the back-off just chosen.
    fn note_backoff(&mut self) {
        let now = self.last_step.unwrap_or_else(Stamp::now);
        let pose = self.odom.pose();
        let travelled = self.odom.travelled();
        let ep = self.backoff.get_or_insert(BackoffEpisode {
            start: pose,
            backed: 0.0,
            mark: travelled,
            backing: false,
            last_backoff: now,
        });
        ep.backing = true;
        ep.mark = travelled;
        ep.last_backoff = now;
    }

    /// Backs away slowly if the region behind is clear (scan up to ±135° plus the memory).
    fn try_backoff(&mut self, d: &Desire, why: &str) -> Option<Desire> {
        let backed = self.backed_so_far();
        let b = finite_or(self.config.safety.backoff_speed_mps, 0.0).abs();
        let max = finite_or(self.config.safety.backoff_max_m, 0.0).max(0.0);
        if b <= V_MIN || backed >= max {
            return None;
        }
        let now = self.last_step.unwrap_or_else(Stamp::now);
        let seen = self.rear_seen_recently(now);
        for w in [0.0, BACKOFF_TURN, -BACKOFF_TURN] {
            let mut sweep = self.horizon(-b, w);
            let extra = (sweep.s.abs() + BACKOFF_LOOK_M) / sweep.s.abs().max(1e-6);
            sweep.s *= extra;
            sweep.theta *= extra;
            // The scanner cannot look behind: back only into what it saw lately, or straight
            // back along the robot's own trail.
            let known = seen || (w == 0.0 && self.odom.retraces(sweep.s.abs() + 0.05));
            if known && self.check_sweep(sweep).is_free() {
                self.note_backoff();
                return Some(Desire {
                    v: -b,
                    w,
                    behaviour: Behaviour::BackOff,
                    reason: format!(
                        "{}; {why}: backing away ({backed:.2} of {max:.2} m this episode)",
                        d.reason
                    ),
                });
            }
        }
        // Straight back is blocked or unknown: back along the arc to a pose of the robot's
        // own trail (it drove in turning, so its way out is curved). The body was there
        // moments ago; the check keeps it off every point seen or remembered since.
        let target = self
            .odom
            .trail_behind(TRAIL_NEAR_M, TRAIL_FAR_M, TRAIL_MAX_TURN_RAD)?;
        let d2 = target.x * target.x + target.y * target.y;
        let w = clamp_abs(-b * 2.0 * target.y / d2.max(1e-6), 2.0 * BACKOFF_TURN);
        let mut sweep = self.horizon(-b, w);
        let extra = (sweep.s.abs() + BACKOFF_LOOK_M) / sweep.s.abs().max(1e-6);
        sweep.s *= extra;
        sweep.theta *= extra;
        if !self.check_sweep(sweep).is_free() {
            return None;
        }
        self.note_backoff();
        Some(Desire {
            v: -b,
            w,
            behaviour: Behaviour::BackOff,
            reason: format!(
                "{}; {why}: backing along its own track ({backed:.2} of {max:.2} m this episode)",
                d.reason
            ),
        })
    }

    fn behind_reason(&mut self) -> &'static str {
        let backed = self.backed_so_far();
        let now = self.last_step.unwrap_or_else(Stamp::now);
        if !self.rear_seen_recently(now) && !self.odom.retraces(BACKOFF_LOOK_M) {
            "region behind not seen lately"
        } else if backed >= finite_or(self.config.safety.backoff_max_m, 0.0) {
            "backed away as far as allowed"
        } else {
            "behind blocked too"
        }
    }
}

/// `from` moved toward `to` by at most `step` (a finite result for any input).
fn approach(from: f64, to: f64, step: f64) -> f64 {
    if !from.is_finite() || !to.is_finite() {
        return if to.is_finite() { to } else { 0.0 };
    }
    from + (to - from).clamp(-step.abs(), step.abs())
}

/// atan2 to within 0.01° (a beam is 1°), several times cheaper than `f64::atan2`; it runs
/// for every remembered point on every scan.
fn fast_atan2(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    if x == 0.0 && y == 0.0 {
        return 0.0;
    }
    let (ax, ay) = (x.abs(), y.abs());
    let (t, swap) = if ay > ax {
        (ax / ay, true)
    } else {
        (ay / ax, false)
    };
    // Minimax polynomial for atan on [0, 1].
    let t2 = t * t;
    let mut r = t
        * (0.999_866_0
            + t2 * (-0.330_299_5 + t2 * (0.180_141_0 + t2 * (-0.085_133_0 + t2 * 0.020_835_1))));
    if swap {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 { -r } else { r }
}

fn finite_or(x: f64, default: f64) -> f64 {
    if x.is_finite() { x } else { default }
}

fn clamp_abs(x: f64, max: f64) -> f64 {
    if !x.is_finite() {
        return 0.0;
    }
    x.clamp(-max, max)
}

fn flip(t: Turn) -> Turn {
    match t {
        Turn::Left => Turn::Right,
        Turn::Right => Turn::Left,
    }
}

fn turn_name(t: Turn) -> &'static str {
    match t {
        Turn::Left => "left",
        Turn::Right => "right",
    }
}

fn describe(p: Option<Point>) -> String {
    match p {
        Some(p) => format!(
            "a hit at {:.2} m, {:.0}°",
            p.x.hypot(p.y),
            p.y.atan2(p.x).to_degrees()
        ),
        None => "an obstacle".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::{Visited, fast_atan2};
    use std::time::Duration;

    #[test]
    fn new_ground_is_ground_not_entered_before_the_last_seconds() {
        let t0 = scout_types::Stamp::now();
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        let mut v = Visited::default();
        // Driving on: each cell is new, the own track just behind does not count.
        for i in 0..20 {
            assert!(v.visit(0.2 * i as f64, 0.0, at(0.4 * i as f64)), "step {i}");
        }
        // Back along the same line a minute later: nothing is new, also 0.4 m beside it.
        assert!(!v.visit(2.0, 0.0, at(60.0)));
        assert!(!v.visit(1.0, 0.4, at(61.0)));
        // 2 m beside it is.
        assert!(v.visit(1.0, 2.0, at(62.0)));
        assert!(!v.visit(f64::NAN, 0.0, at(63.0)));
        v.clear();
        assert!(v.visit(2.0, 0.0, at(64.0)));
    }

    #[test]
    fn fast_atan2_is_close() {
        for i in 0..3600 {
            let a = (i as f64 / 10.0 - 180.0).to_radians();
            for r in [0.01, 1.0, 100.0] {
                let (y, x) = (r * a.sin(), r * a.cos());
                let e = scout_types::angle::wrap_pi(fast_atan2(y, x) - y.atan2(x)).abs();
                assert!(e < 2e-4, "{a} {e}");
            }
        }
        assert_eq!(fast_atan2(0.0, 0.0), 0.0);
    }
}
