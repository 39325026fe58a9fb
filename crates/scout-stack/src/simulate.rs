//! The stack against the simulated world.
//!
//! The stack is exactly the one of `scout run` ([`Stack`]); only the far ends of its two
//! transports are emulated devices ([`scout_sim::Simulation`]). The goal comes from the world
//! file and is set through [`scout_types::bus::Controls::set_waypoints`], as the dashboard
//! would.
//!
//! Time: [`simulate`] runs on the caller's runtime, in real time on a normal one. On a
//! [`paused_runtime`] the clock jumps to the next timer whenever every task waits: as fast as
//! possible and deterministic for a seed, or paced to a multiple of real time ([`RunSpec`]'s
//! `pace`). [`run_world`] is such a run as a plain function, for benchmarks and tests.

use crate::pace::Pace;
use crate::progress::ProgressLines;
use crate::report::{StallReport, TIMELINE_CAP};
use crate::{
    BatteryResult, Devices, LevelReached, Note, Progress, Recording, Sample, SimReport, SimResult,
    Stack, StackError,
};
use scout_gps::track::cross_track;
use scout_sim::errors::{ErrorStats, ErrorSummary};
use scout_sim::geom::Pose;
use scout_sim::record::Decimated;
use scout_sim::{Fault, Outcome, Simulation, World};
use scout_telemetry::TelemetryOptions;
use scout_types::angle::{true_heading_deg, wrap_deg_180, wrap_deg_360};
use scout_types::config::Config;
use scout_types::pose::PoseEstimate;
use scout_types::{GoalState, Mission, Sensors, Stamp};
use std::time::Duration;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// How long the stack may take to stop at the end of a run, in simulated time.
const STACK_DEADLINE: Duration = Duration::from_secs(2);
/// How long the simulation may take to stop after the stack.
const SIM_DEADLINE: Duration = Duration::from_secs(2);
/// The emulated board's time to read what the link sent last, before the world stops.
const LAST_READ: Duration = Duration::from_millis(50);

/// What one run is.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub world: World,
    pub config: Config,
    pub seed: u64,
    pub faults: Vec<Fault>,
    /// `None`: no dashboard.
    pub telemetry: Option<TelemetryOptions>,
    /// Record the run (with a dashboard: where it records; without: a recorder of its own).
    pub record: Option<Recording>,
    /// What to print as the run goes (stdout).
    pub progress: Progress,
    /// On a paused clock: keep to this many times real time (`None` = as fast as possible).
    pub pace: Option<f64>,
    /// `true`: the run ends when the robot is at the world's goal. `false` (a run with a
    /// dashboard): that goal is only the first; at a goal the robot waits for the next one,
    /// and only `token`, a collision or `config.sim.timeout_s` end the run.
    pub stop_at_goal: bool,
    /// A mission to fly instead of the world's goal (`scout sim --mission`): its last
    /// waypoint becomes the world's goal.
    pub mission: Option<Mission>,
}

/// A current-thread runtime whose clock starts paused: the virtual time of [`simulate`].
///
/// Its random generator is seeded, so that two runs of one world and seed are the same run:
/// Tokio draws on it to order the tasks waiting on one `watch` value (`docs/simulator.md`).
/// The seed needs the `tokio_unstable` build flag, which `.cargo/config.toml` sets; a build
/// without it runs unseeded (nearly, not exactly, deterministic).
pub fn paused_runtime() -> std::io::Result<tokio::runtime::Runtime> {
    let mut builder = tokio::runtime::Builder::new_current_thread();
    builder.enable_all().start_paused(true);
    #[cfg(tokio_unstable)]
    builder.rng_seed(tokio::runtime::RngSeed::from_bytes(b"scout simulator"));
    builder.build()
}

/// Runs `spec` on the current runtime until an outcome or `token` is cancelled.
///
/// Order at the end: the stack is stopped first (the arm link sends its stop to the
/// still-running emulated board), then the simulation.
pub async fn simulate(spec: RunSpec, token: CancellationToken) -> Result<SimReport, StackError> {
    simulate_recording(spec, token, RecordCaps::default()).await
}

/// How many samples a run's records keep at most (see [`SimReport`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RecordCaps {
    pub(crate) timeline: usize,
    pub(crate) path: usize,
}

impl Default for RecordCaps {
    fn default() -> Self {
        Self {
            timeline: TIMELINE_CAP,
            path: scout_sim::sim::PATH_CAP,
        }
    }
}

/// [`simulate`] with the records kept within `caps`.
pub(crate) async fn simulate_recording(
    spec: RunSpec,
    token: CancellationToken,
    caps: RecordCaps,
) -> Result<SimReport, StackError> {
    let RunSpec {
        world,
        config,
        seed,
        faults,
        telemetry,
        record,
        progress,
        pace,
        stop_at_goal,
        mission,
    } = spec;
    // A mission's last waypoint is the goal the simulator's outcome is about.
    let mut world = world;
    if let Some(last) = mission.as_ref().and_then(|m| m.waypoints.last()) {
        world.goal = world.datum.to_local(last.lat_deg, last.lon_deg);
    }
    // The simulator halts the robot for good once the world's goal is reached. A run that
    // waits for further goals gives it none to reach, so the robot can drive on to the next.
    let mut sim_world = world.clone();
    if !stop_at_goal {
        sim_world.goal_radius = f64::NEG_INFINITY;
    }
    let sim_tracker = TaskTracker::new();
    let sim_token = CancellationToken::new();
    let (sim, devices) = Simulation::spawn_recording(
        &sim_tracker,
        sim_token.clone(),
        sim_world,
        &config,
        seed,
        faults,
        caps.path,
    );
    let stack = Stack::start_recording(
        &token,
        config,
        Devices {
            laser: devices.laser,
            arm: devices.arm,
        },
        telemetry,
        record,
    )?;
    if let Some(t) = &stack.telemetry {
        println!("dashboard: {}", t.dashboard_url());
    }
    let mission = match mission {
        Some(m) => m,
        None => Mission {
            waypoints: vec![
                world
                    .datum
                    .geo_point(world.goal)
                    .ok_or(StackError::GoalPosition)?,
            ],
            ..Mission::default()
        },
    };
    let mut xtrack = CrossTrack::new(&world, &mission);
    stack
        .controls
        .set_mission(mission.waypoints.clone(), mission.options.clone());

    let mut status = sim.status();
    let mut timeline = Decimated::new(caps.timeline);
    let mut errors = PoseErrors::new(&world, &stack.bus.config.borrow());
    let mut battery = BatteryTrack::new(&world);
    let mut stack_arrived = false;
    let mut stalls = StallReport::default();
    let mut stack_stalled = false;
    let mut waiting = false;
    let mut lines = ProgressLines::new(progress);
    let pace = Pace::new(pace);
    let interrupted = loop {
        tokio::select! {
            biased;
            _ = token.cancelled() => break true,
            _ = stack.failed() => break true,
            changed = status.changed() => {
                if changed.is_err() {
                    break true;
                }
                let s = status.borrow_and_update().clone();
                errors.sample(
                    &s.pose,
                    stack.bus.pose.borrow().as_ref(),
                    stack.bus.sensors.borrow().as_ref(),
                );
                let behaviour = stack.bus.drive.borrow().behaviour;
                let returning = battery.sample(&s, stack.bus.power.borrow().as_ref());
                if !returning {
                    // The way back is not the mission's legs.
                    xtrack.sample(&s, &stack.bus.goal.borrow().state);
                }
                let sample = Sample::of(&s, behaviour);
                if !timeline.push(sample) && s.outcome.is_some() {
                    // The step of the outcome is kept whatever the thinning.
                    timeline.set_last(sample);
                }
                if let Some(line) =
                    lines.line(&s, behaviour, || stack.bus.trace.borrow().reason.clone())
                {
                    println!("{line}");
                }
                pace.hold();
                if s.outcome.is_some() {
                    break false;
                }
                if stalls.note(&s, &stack.bus.stall.borrow()) && lines.on() {
                    println!("stall detected at {:.1} s: {}", s.time_s, stack.bus.trace.borrow().reason);
                }
                // The stack ended the mission on its stalls and has stopped.
                if stalls.mission_ended.is_some() && s.speed == 0.0 && s.wheels.is_stopped() {
                    stack_stalled = true;
                    break false;
                }
                // The stack says it is there and has stopped: as far as its GPS can tell, it
                // reached the goal (the result says how far off the truth is).
                let arrived = matches!(stack.bus.goal.borrow().state, GoalState::Reached)
                    && s.speed == 0.0
                    && s.wheels.is_stopped();
                if arrived && stop_at_goal {
                    stack_arrived = true;
                    break false;
                }
                if arrived && !waiting && lines.on() {
                    println!(
                        "goal reached at {:.1} s: waiting for the next goal (Ctrl-C ends the run)",
                        s.time_s
                    );
                }
                waiting = arrived;
            }
        }
    };
    // Stop the stack while the emulated devices still listen, so the stop reaches the board.
    let stops_before = sim.status().borrow().board_stops;
    stack.shutdown(STACK_DEADLINE).await;
    tokio::time::sleep(LAST_READ).await;
    let last = sim.status().borrow().clone();
    sim_token.cancel();
    sim_tracker.close();
    let _ = tokio::time::timeout(SIM_DEADLINE, sim_tracker.wait()).await;
    if lines.on() && last.board_stops > stops_before {
        println!("board: stop command received at shutdown");
    }
    if let Some(failure) = stack.failure() {
        return Err(StackError::ActorFailed(failure));
    }
    let result = SimResult {
        result: match (interrupted, last.outcome) {
            (_, Some(o)) => o.as_str(),
            (false, None) if stack_arrived => Outcome::Reached.as_str(),
            (false, None) if stack_stalled => "stalled",
            (true, None) => "interrupted",
            (false, None) => "timeout",
        },
        time_s: round3(last.time_s),
        motion_time_s: last.motion_start_s.map(|t0| round3(last.time_s - t0)),
        path_m: round3(last.path_m),
        min_clearance_m: round3(last.min_clearance_m),
        seed,
        world: world.name.clone(),
        distance_to_goal_m: round3(last.distance_to_goal),
        board_stops: last.board_stops,
        raw_fix_error_m: sim.raw_fix_error().map(round3_summary),
        xtrack_error_m: xtrack.truth.summary().map(round3_summary),
        xtrack_nav_m: xtrack.nav.summary().map(round3_summary),
        pose_error_m: errors.position.summary().map(round3_summary),
        heading_error_deg: errors.heading.summary().map(round3_summary),
        raw_heading_error_deg: errors.compass.summary().map(round3_summary),
        arrival_accuracy_m: stack_arrived
            .then(|| {
                stack
                    .bus
                    .pose
                    .borrow()
                    .as_ref()
                    .map(|e| round3(e.ellipse.semi_major_m))
            })
            .flatten(),
        stalls: StallReport {
            count: last.stalls,
            delays_s: stalls.delays_s.iter().map(|d| round3(*d)).collect(),
            ..stalls
        },
        battery: battery.result(stack_arrived, &last),
    };
    Ok(SimReport {
        result,
        path: sim.path(),
        timeline: timeline.into_vec(),
        status: last,
    })
}

impl StallReport {
    /// Takes the simulator's status and the stack's stall telemetry at one physics step;
    /// returns whether the stack declared a new stall.
    fn note(&mut self, s: &scout_sim::SimStatus, stack: &scout_types::StallStatus) -> bool {
        self.count = s.stalls;
        if stack.mission_ended.is_some() {
            self.mission_ended.clone_from(&stack.mission_ended);
        }
        if stack.count <= self.detected {
            return false;
        }
        self.detected = stack.count;
        // A detection belongs to the episode in force, or to one that ended moments ago (the
        // response stops the wheels, which ends the episode in the simulator).
        match s.stall_started_s {
            Some(t0) if s.held || s.time_s - t0 < DETECTION_WINDOW_S => {
                self.delays_s.push(s.time_s - t0)
            }
            _ => self.false_detections += 1,
        }
        true
    }
}

/// A detection this long after an episode's start still counts as its detection, s.
const DETECTION_WINDOW_S: f64 = 10.0;

/// The cross-track error of a run: the robot's true position against the line of the leg
/// the stack is on (from the start for the first leg, then from waypoint to waypoint), at
/// every physics step while it seeks a waypoint; and the same error as the navigator sees
/// it (on its GPS fixes), to tell the steering from the receiver's error.
#[derive(Debug)]
struct CrossTrack {
    /// The start and the waypoints in the world frame.
    start: [f64; 2],
    waypoints: Vec<[f64; 2]>,
    truth: ErrorStats,
    nav: ErrorStats,
}

impl CrossTrack {
    fn new(world: &World, mission: &Mission) -> Self {
        Self {
            start: [world.start.x, world.start.y],
            waypoints: mission
                .waypoints
                .iter()
                .map(|p| {
                    let v = world.datum.to_local(p.lat_deg, p.lon_deg);
                    [v.x, v.y]
                })
                .collect(),
            truth: ErrorStats::default(),
            nav: ErrorStats::default(),
        }
    }

    fn sample(&mut self, s: &scout_sim::SimStatus, goal: &GoalState) {
        let GoalState::Seeking { waypoint, leg, .. } = goal else {
            return;
        };
        let Some(&to) = self.waypoints.get(*waypoint) else {
            return;
        };
        let from = match waypoint.checked_sub(1) {
            Some(i) => self.waypoints.get(i).copied().unwrap_or(self.start),
            None => self.start,
        };
        // The world frame is x east, y north, as the track module's plane.
        self.truth.push(cross_track(from, to, [s.pose.x, s.pose.y]));
        if let Some(x) = leg.xtrack_m {
            self.nav.push(x);
        }
    }
}

/// The battery over a run: the power monitor's states at the physics steps.
#[derive(Debug)]
struct BatteryTrack {
    start: Pose,
    start_v: Option<f64>,
    last: Option<scout_types::power::PowerState>,
    level: scout_types::power::PowerLevel,
    levels: Vec<LevelReached>,
    notes: Vec<Note>,
    returned: bool,
}

impl BatteryTrack {
    fn new(world: &World) -> Self {
        Self {
            start: world.start,
            start_v: None,
            last: None,
            level: scout_types::power::PowerLevel::Ok,
            levels: Vec::new(),
            notes: Vec::new(),
            returned: false,
        }
    }

    /// One physics step; whether the robot is on its way back.
    fn sample(
        &mut self,
        s: &scout_sim::SimStatus,
        power: Option<&scout_types::power::PowerState>,
    ) -> bool {
        let Some(p) = power else { return false };
        self.start_v.get_or_insert(p.volts);
        if p.level != self.level {
            self.level = p.level;
            self.levels.push(LevelReached {
                level: p.level.as_str(),
                t_s: round3(s.time_s),
                energy_wh: round3(p.energy_wh),
                from_start_m: round3(s.pose.pos().dist(self.start.pos())),
                reason: p.reason.clone(),
            });
        }
        if let Some(text) = &p.note
            && self.notes.last().map(|n| &n.text) != Some(text)
        {
            self.notes.push(Note {
                t_s: round3(s.time_s),
                text: text.clone(),
            });
        }
        self.returned |= p.returning;
        if self.last.as_ref().map(|l| l.stamp) != Some(p.stamp) {
            self.last = Some(p.clone());
        }
        p.returning
    }

    fn result(self, arrived: bool, end: &scout_sim::SimStatus) -> Option<BatteryResult> {
        let last = self.last?;
        Some(BatteryResult {
            start_v: round3(self.start_v.unwrap_or(last.volts)),
            end_v: round3(last.volts),
            energy_wh: round3(last.energy_wh),
            wh_per_m: (last.wh_per_m * 1e6).round() / 1e6,
            levels: self.levels,
            returned: self.returned,
            home: self.returned && arrived,
            distance_to_start_m: round3(end.pose.pos().dist(self.start.pos())),
            notes: self.notes,
        })
    }
}

/// The pose estimate's and the raw compass's errors against the simulator's truth.
struct PoseErrors {
    datum: scout_sim::geo::Datum,
    declination_deg: f64,
    mount_offset_deg: f64,
    position: ErrorStats,
    heading: ErrorStats,
    compass: ErrorStats,
}

/// An estimate is moved on to the physics step's instant by at most this, s.
const ESTIMATE_LEAD_MAX_S: f64 = 0.2;

impl PoseErrors {
    fn new(world: &World, config: &Config) -> Self {
        Self {
            datum: world.datum,
            // The raw compass with the declination the stack applies: the configured one, or
            // the variation the simulated receiver reports (the world's).
            declination_deg: config.gps.declination(Some(config.sim.declination_deg)),
            mount_offset_deg: config.gps.mount_offset_deg,
            position: ErrorStats::default(),
            heading: ErrorStats::default(),
            compass: ErrorStats::default(),
        }
    }

    /// One physics step: the truth `pose` against the latest estimate and compass reading.
    fn sample(&mut self, pose: &Pose, estimate: Option<&PoseEstimate>, sensors: Option<&Sensors>) {
        let Some(e) = estimate else { return };
        let e = e.moved_to(Stamp::now(), ESTIMATE_LEAD_MAX_S);
        let at = self.datum.to_local(e.position.lat_deg, e.position.lon_deg);
        self.position.push((at.x - pose.x).hypot(at.y - pose.y));
        let truth = pose.heading_deg();
        self.heading.push(wrap_deg_180(
            wrap_deg_360(90.0 - e.yaw_rad.to_degrees()) - truth,
        ));
        if let Some(h) = sensors.and_then(|s| s.heading) {
            let raw = true_heading_deg(h.magnetic_deg, self.declination_deg, self.mount_offset_deg);
            self.compass.push(wrap_deg_180(raw - truth));
        }
    }
}

/// Millimetres and milliseconds are the result's resolution.
fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// [`round3`] for each figure of an error summary.
fn round3_summary(e: ErrorSummary) -> ErrorSummary {
    ErrorSummary {
        rms: round3(e.rms),
        p95: round3(e.p95),
        max: round3(e.max),
    }
}

/// One headless run on a paused clock, as fast as possible: the function the benchmarks and
/// the system tests call (from any thread; it builds its own runtime).
pub fn run_world(
    world: World,
    config: Config,
    seed: u64,
    faults: Vec<Fault>,
    timeout_s: f64,
) -> Result<SimReport, StackError> {
    run_world_traced(world, config, seed, faults, timeout_s, Progress::Off)
}

/// [`run_world`], recording the run to `record` (an MCAP file `scout replay` reads).
pub fn run_world_recorded(
    world: World,
    config: Config,
    seed: u64,
    faults: Vec<Fault>,
    timeout_s: f64,
    record: &std::path::Path,
) -> Result<SimReport, StackError> {
    let record = Recording {
        target: scout_telemetry::RecordTarget::File(record.to_owned()),
        max_file_bytes: u64::MAX,
    };
    headless(
        world,
        config,
        seed,
        faults,
        timeout_s,
        Progress::Off,
        Some(record),
        None,
    )
}

/// [`run_world`] flying `mission` instead of the world's goal (as `scout sim --mission`).
pub fn run_mission(
    world: World,
    config: Config,
    seed: u64,
    mission: Mission,
    timeout_s: f64,
) -> Result<SimReport, StackError> {
    headless(
        world,
        config,
        seed,
        Vec::new(),
        timeout_s,
        Progress::Off,
        None,
        Some(mission),
    )
}

/// [`run_world`], printing progress lines (behaviour and decision reason) as `progress` says,
/// as `scout sim --headless` does.
pub fn run_world_traced(
    world: World,
    config: Config,
    seed: u64,
    faults: Vec<Fault>,
    timeout_s: f64,
    progress: Progress,
) -> Result<SimReport, StackError> {
    headless(world, config, seed, faults, timeout_s, progress, None, None)
}

#[allow(clippy::too_many_arguments)]
fn headless(
    world: World,
    config: Config,
    seed: u64,
    faults: Vec<Fault>,
    timeout_s: f64,
    progress: Progress,
    record: Option<Recording>,
    mission: Option<Mission>,
) -> Result<SimReport, StackError> {
    let mut config = config;
    config.sim.timeout_s = timeout_s;
    let rt = paused_runtime().map_err(StackError::Runtime)?;
    rt.block_on(simulate(
        RunSpec {
            world,
            config,
            seed,
            faults,
            telemetry: None,
            record,
            progress,
            pace: None,
            stop_at_goal: true,
            mission,
        },
        CancellationToken::new(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run past the records' caps (small ones here; the real ones hold 655 s of timeline
    /// and 54 minutes of path): each record stays within its cap, spread evenly from the start
    /// to the outcome, and the summary still covers the whole run.
    #[test]
    fn a_long_run_keeps_its_records_within_their_caps_and_spread_over_the_run() {
        let world = World::from_toml("goal = { x = 0.0, y = 5000.0 }", "far.toml").unwrap();
        let mut config = Config::default();
        config.sim.timeout_s = 20.0;
        let spec = RunSpec {
            world,
            config,
            seed: 1,
            faults: Vec::new(),
            telemetry: None,
            record: None,
            progress: Progress::Off,
            pace: None,
            stop_at_goal: true,
            mission: None,
        };
        let caps = RecordCaps {
            timeline: 64,
            path: 16,
        };
        let rt = paused_runtime().unwrap();
        let r = rt
            .block_on(simulate_recording(spec, CancellationToken::new(), caps))
            .unwrap();
        assert_eq!(r.result.result, "timeout");
        assert!(r.result.path_m > 5.0, "{:?}", r.result);
        // 2,000 physics steps and 200 path poses offered.
        assert!(
            (33..=64).contains(&r.timeline.len()),
            "{}",
            r.timeline.len()
        );
        assert!((9..=16).contains(&r.path.len()), "{}", r.path.len());
        let t: Vec<f64> = r.timeline.iter().map(|s| s.t).collect();
        assert!(t[0] < 0.05, "{t:?}");
        assert!(
            *t.last().unwrap() >= 20.0,
            "the outcome's step is kept: {t:?}"
        );
        // Evenly spaced up to the last one (which may be the outcome's own step).
        let gaps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let first = gaps[0];
        assert!(first >= 0.3, "thinned: {gaps:?}");
        assert!(
            gaps[..gaps.len() - 1]
                .iter()
                .all(|g| (g - first).abs() < 0.015),
            "{gaps:?}"
        );
        assert_eq!(r.path.last(), Some(&r.status.pose));
        assert!(r.path[0].y.abs() < 1e-9, "{:?}", r.path[0]);
    }
}
