//! `scout sim`: the whole stack against the simulated world.
//!
//! The stack is exactly the one of `scout run` ([`crate::stack::Stack`]); only the far ends of
//! its two transports are emulated devices ([`scout_sim::Simulation`]). The goal comes from
//! the world file and is set through [`scout_types::bus::Controls::set_waypoints`], as the
//! dashboard would.
//!
//! Time: `--speed 1` runs in real time on the caller's runtime. Any other speed runs on a
//! current-thread runtime with a paused clock in a thread of its own: `--speed 0` as fast as
//! possible (deterministic for a `--seed`), `--speed X` paced to X times real time.
//! [`run_world`] is the same run as a plain function, for benchmarks and tests.

use crate::stack::{Devices, Stack};
use anyhow::Context;
use scout_sim::geom::{Footprint, Pose};
use scout_sim::world::Obstacle;
use scout_sim::{Fault, Outcome, SimStatus, Simulation, World};
use scout_telemetry::{TelemetryOptions, WorldInfo};
use scout_types::config::Config;
use scout_types::{Behaviour, GoalState};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// Exit status: the goal was reached.
pub const EXIT_REACHED: u8 = 0;
/// Exit status: the robot hit something.
pub const EXIT_COLLISION: u8 = 1;
/// Exit status: timeout.
pub const EXIT_TIMEOUT: u8 = 2;
/// Exit status: bad arguments or world.
pub const EXIT_BAD_INPUT: u8 = 3;
/// Exit status: stopped by a signal before an outcome.
pub const EXIT_INTERRUPTED: u8 = 130;

/// `scout sim` options.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Exit status: 0 reached, 1 collision, 2 timeout, 3 bad arguments or world, \
                        130 interrupted.\nThe last line on stdout is the JSON result."
)]
pub struct SimArgs {
    /// World file: TOML (see docs/simulator.md) or a BARN grid (.txt) [default: the built-in field]
    #[arg(long, value_name = "FILE")]
    pub world: Option<PathBuf>,
    /// No dashboard: progress lines and the result only
    #[arg(long)]
    pub headless: bool,
    /// Times real time; 0 = as fast as possible on virtual time (deterministic for --seed)
    #[arg(long, default_value_t = 1.0, value_name = "X")]
    pub speed: f64,
    /// Give up after this many seconds of simulated time [default: sim.timeout_s]
    #[arg(long, value_name = "S")]
    pub timeout: Option<f64>,
    /// Inject a fault, KIND@T[+DURATION][:ARG] (repeatable). Kinds: laser-unplug,
    /// laser-garbage, link-drop, gps-outage, gps-jump (ARG metres), compass-bias (ARG degrees)
    #[arg(long = "fault", value_name = "FAULT", value_parser = parse_fault)]
    pub faults: Vec<Fault>,
    /// Write a picture of the world, the path driven and the goal
    #[arg(long, value_name = "FILE")]
    pub svg: Option<PathBuf>,
    /// Seed of every random model (noise, dropouts, GPS errors)
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Dashboard address [default: telemetry.http_bind]
    #[arg(long, value_name = "ADDR")]
    pub http: Option<String>,
    /// Dashboard bearer token [default: telemetry.token]
    #[arg(long)]
    pub token: Option<String>,
    /// Record this run to one MCAP file (not with --headless or --speed 0) [default: a file per
    /// run in record.dir, when record.enabled]
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Instead of a progress line a second, a trace line every S simulated seconds with the
    /// pose and the motion (x, y, heading, v, ω), e.g. 0.05 to follow a manoeuvre scan by scan
    #[arg(long, value_name = "S", value_parser = parse_trace_period)]
    pub trace_every: Option<f64>,
}

/// A trace period: positive and finite, s.
pub fn parse_trace_period(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|e| format!("not a number of seconds: {s:?} ({e})"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!(
            "the trace period must be a positive number of seconds, not {s:?}"
        ))
    }
}

/// How a run reports on stdout as it goes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Progress {
    /// Nothing until the result.
    #[default]
    Off,
    /// A line every simulated second: goal distance, speed, behaviour, clearance, path, and
    /// the decision's reason.
    EverySecond,
    /// A line every `period_s` of simulated time with the pose and the motion (x, y, heading,
    /// v, ω), behaviour, clearance and reason: to read a manoeuvre decision by decision.
    Trace { period_s: f64 },
}

impl Progress {
    /// `--progress` / `--trace-every` as one value.
    pub fn of(progress: bool, trace_every: Option<f64>) -> Self {
        match trace_every {
            Some(period_s) => Self::Trace { period_s },
            None if progress => Self::EverySecond,
            None => Self::Off,
        }
    }
}

fn parse_fault(s: &str) -> Result<Fault, String> {
    s.parse()
        .map_err(|e: scout_sim::fault::FaultError| e.to_string())
}

/// The result of one run, as printed in the last line.
///
/// "reached": the robot's centre came within the world's goal radius, or the stack reported
/// the goal reached (by its GPS) and stopped; `distance_to_goal_m` is the true distance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimResult {
    /// "reached", "collision", "timeout" (or "interrupted").
    pub result: &'static str,
    /// Simulated seconds from the start to the end of the run.
    pub time_s: f64,
    /// The BARN clock: from the first 0.1 m of motion to the end, s (`None`: never moved).
    pub motion_time_s: Option<f64>,
    pub path_m: f64,
    pub min_clearance_m: f64,
    pub seed: u64,
    pub world: String,
    /// Final distance to the goal, m.
    pub distance_to_goal_m: f64,
    /// Stop commands the emulated board obeyed.
    pub board_stops: u64,
}

impl SimResult {
    pub fn outcome(&self) -> Option<Outcome> {
        match self.result {
            "reached" => Some(Outcome::Reached),
            "collision" => Some(Outcome::Collision),
            "timeout" => Some(Outcome::Timeout),
            _ => None,
        }
    }

    fn exit_code(&self) -> u8 {
        match self.outcome() {
            Some(Outcome::Reached) => EXIT_REACHED,
            Some(Outcome::Collision) => EXIT_COLLISION,
            Some(Outcome::Timeout) => EXIT_TIMEOUT,
            None => EXIT_INTERRUPTED,
        }
    }
}

/// Everything a run produced.
#[derive(Debug, Clone)]
pub struct SimReport {
    pub result: SimResult,
    /// The path driven, a pose every 0.1 s.
    pub path: Vec<Pose>,
    /// Every physics step: what the robot did and which behaviour was in control.
    pub timeline: Vec<Sample>,
    pub status: SimStatus,
}

/// The robot at one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub pose: Pose,
    pub speed: f64,
    pub turn_rate: f64,
    /// The emulated board's wheels stand still.
    pub wheels_stopped: bool,
    /// The behaviour of the latest drive command.
    pub behaviour: Behaviour,
}

/// What one run is.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub world: World,
    pub config: Config,
    pub seed: u64,
    pub faults: Vec<Fault>,
    /// `None`: no dashboard.
    pub telemetry: Option<TelemetryOptions>,
    /// What to print as the run goes (stdout).
    pub progress: Progress,
    /// On a paused clock: keep to this many times real time (`None` = as fast as possible).
    pub pace: Option<f64>,
}

/// Runs `spec` on the current runtime until an outcome or `token` is cancelled.
///
/// Order at the end: the stack is cancelled first and waited for (the arm link sends its stop
/// to the still-running emulated board), then the simulation.
pub async fn simulate(spec: RunSpec, token: CancellationToken) -> anyhow::Result<SimReport> {
    let RunSpec {
        world,
        config,
        seed,
        faults,
        telemetry,
        progress,
        pace,
    } = spec;
    let sim_tracker = TaskTracker::new();
    let stack_tracker = TaskTracker::new();
    let sim_token = CancellationToken::new();
    let stack_token = token.child_token();
    let (sim, devices) = Simulation::spawn(
        &sim_tracker,
        sim_token.clone(),
        world.clone(),
        &config,
        seed,
        faults,
    );
    let stack = Stack::start(
        &stack_tracker,
        stack_token.clone(),
        config,
        Devices {
            laser: devices.laser,
            arm: devices.arm,
        },
        telemetry,
    )
    .context("starting the dashboard")?;
    if let Some(t) = &stack.telemetry {
        println!("dashboard: {}", t.dashboard_url());
    }
    let goal = world
        .datum
        .geo_point(world.goal)
        .context("the world's goal is not a valid WGS84 position")?;
    stack.controls.set_waypoints(vec![goal]);

    let mut status = sim.status();
    let mut timeline = Vec::new();
    let mut stack_arrived = false;
    let mut next_progress = 0.0;
    let real_start = std::time::Instant::now();
    let virt_start = tokio::time::Instant::now();
    let interrupted = loop {
        tokio::select! {
            _ = token.cancelled() => break true,
            changed = status.changed() => {
                if changed.is_err() {
                    break true;
                }
                let s = status.borrow_and_update().clone();
                let behaviour = stack.bus.drive.borrow().behaviour;
                timeline.push(Sample {
                    t: s.time_s,
                    pose: s.pose,
                    speed: s.speed,
                    turn_rate: s.turn_rate,
                    wheels_stopped: s.wheels.is_stopped(),
                    behaviour,
                });
                if progress != Progress::Off && s.time_s >= next_progress {
                    let reason = stack.bus.trace.borrow().reason.clone();
                    let line = match progress {
                        Progress::Trace { period_s } => {
                            next_progress = s.time_s + period_s;
                            trace_line(&s, behaviour, &reason)
                        }
                        _ => {
                            next_progress = s.time_s.floor() + 1.0;
                            progress_line(&s, behaviour, &reason)
                        }
                    };
                    println!("{line}");
                }
                if let Some(x) = pace.filter(|x| *x > 0.0) {
                    // Hold the (paused) clock back until real time catches up.
                    let virt = virt_start.elapsed().as_secs_f64() / x;
                    let real = real_start.elapsed().as_secs_f64();
                    if virt > real {
                        std::thread::sleep(Duration::from_secs_f64(virt - real));
                    }
                }
                if s.outcome.is_some() {
                    break false;
                }
                // The stack says it is there and has stopped: as far as its GPS can tell, it
                // reached the goal (the result says how far off the truth is).
                if matches!(stack.bus.goal.borrow().state, GoalState::Reached)
                    && s.speed == 0.0
                    && s.wheels.is_stopped()
                {
                    stack_arrived = true;
                    break false;
                }
            }
        }
    };
    // Stop the stack while the emulated devices still listen, so the stop reaches the board.
    let stops_before = sim.status().borrow().board_stops;
    stack_token.cancel();
    stack_tracker.close();
    if tokio::time::timeout(Duration::from_secs(2), stack_tracker.wait())
        .await
        .is_err()
    {
        tracing::warn!("the stack did not stop within 2 s");
    }
    // Let the emulated board read what the link sent last.
    tokio::time::sleep(Duration::from_millis(50)).await;
    let last = sim.status().borrow().clone();
    sim_token.cancel();
    sim_tracker.close();
    let _ = tokio::time::timeout(Duration::from_secs(2), sim_tracker.wait()).await;
    if progress != Progress::Off && last.board_stops > stops_before {
        println!("board: stop command received at shutdown");
    }
    let result = SimResult {
        result: match (interrupted, last.outcome) {
            (_, Some(o)) => o.as_str(),
            (false, None) if stack_arrived => Outcome::Reached.as_str(),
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
    };
    Ok(SimReport {
        result,
        path: sim.path(),
        timeline,
        status: last,
    })
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn behaviour_name(behaviour: Behaviour) -> String {
    serde_json::to_value(behaviour)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_else(|| format!("{behaviour:?}"))
}

/// One `--trace-every` line: where the robot is and how it moves (the simulator's truth), what
/// decided and why.
fn trace_line(s: &SimStatus, behaviour: Behaviour, reason: &str) -> String {
    format!(
        "t {:8.3} s  x {:7.2} y {:7.2} m  heading {:6.1}°  v {:5.2} m/s  ω {:5.2} rad/s  {:<13} clearance {:4.2} m  ({reason})",
        s.time_s,
        s.pose.x,
        s.pose.y,
        s.pose.yaw.to_degrees(),
        s.speed,
        s.turn_rate,
        behaviour_name(behaviour),
        s.clearance_m
    )
}

fn progress_line(s: &SimStatus, behaviour: Behaviour, reason: &str) -> String {
    let b = behaviour_name(behaviour);
    let faults = if s.faults.is_empty() {
        String::new()
    } else {
        format!("  faults {}", s.faults.join(","))
    };
    format!(
        "t {:6.1} s  goal {:6.1} m  speed {:5.2} m/s  {:<13} clearance {:4.2} m  path {:6.1} m{faults}  ({reason})",
        s.time_s, s.distance_to_goal, s.speed, b, s.clearance_m, s.path_m
    )
}

/// One headless run on a paused clock, as fast as possible: the function the benchmarks and
/// the system tests call (from any thread; it builds its own runtime).
pub fn run_world(
    world: World,
    config: Config,
    seed: u64,
    faults: Vec<Fault>,
    timeout_s: f64,
) -> anyhow::Result<SimReport> {
    run_world_traced(world, config, seed, faults, timeout_s, Progress::Off)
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
) -> anyhow::Result<SimReport> {
    let mut config = config;
    config.sim.timeout_s = timeout_s;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .context("building the simulation runtime")?;
    rt.block_on(simulate(
        RunSpec {
            world,
            config,
            seed,
            faults,
            telemetry: None,
            progress,
            pace: None,
        },
        CancellationToken::new(),
    ))
}

/// The world's obstacles as outlines for the dashboard's track view.
pub fn world_info(world: &World) -> Option<WorldInfo> {
    let origin = world.datum.geo_point(scout_sim::geom::Vec2::default())?;
    let obstacles = world
        .obstacles
        .iter()
        .map(|o| match o {
            Obstacle::Circle { c, r } => (0..12)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 12.0;
                    [c.x + r * a.cos(), c.y + r * a.sin()]
                })
                .collect(),
            Obstacle::Polygon { points } | Obstacle::Wall { points } => {
                points.iter().map(|p| [p.x, p.y]).collect()
            }
        })
        .collect();
    Some(WorldInfo {
        name: world.name.clone(),
        origin,
        obstacles,
    })
}

/// `scout sim`.
pub async fn run(
    args: SimArgs,
    config: Config,
    token: CancellationToken,
) -> anyhow::Result<ExitCode> {
    let world = match &args.world {
        Some(p) => match World::load(p) {
            Ok(w) => w,
            Err(e) => {
                eprintln!("error: {e}");
                return Ok(ExitCode::from(EXIT_BAD_INPUT));
            }
        },
        None => World::default_world(),
    };
    if !(args.speed.is_finite() && args.speed >= 0.0) {
        eprintln!(
            "error: --speed {} must be 0 or a positive number",
            args.speed
        );
        return Ok(ExitCode::from(EXIT_BAD_INPUT));
    }
    let mut config = config;
    if let Some(t) = args.timeout {
        if !(t.is_finite() && t > 0.0) {
            eprintln!("error: --timeout {t} must be a positive number of seconds");
            return Ok(ExitCode::from(EXIT_BAD_INPUT));
        }
        config.sim.timeout_s = t;
    }
    let fp = Footprint::from_config(&config.robot);
    if world.collides(&fp.at(&world.start)) {
        eprintln!(
            "error: {}: the robot ({} × {} m) overlaps an obstacle at its start",
            world.name, config.robot.length_m, config.robot.width_m
        );
        return Ok(ExitCode::from(EXIT_BAD_INPUT));
    }
    if config.gps.declination_deg != config.sim.declination_deg {
        tracing::info!(
            "the simulated world's declination is {}° (sim.declination_deg), the stack assumes {}° \
             (gps.declination_deg): the compass will be off by the difference",
            config.sim.declination_deg,
            config.gps.declination_deg
        );
    }
    let telemetry = if args.headless || args.speed == 0.0 {
        if !args.headless {
            tracing::info!("--speed 0 runs headless (no dashboard)");
        }
        None
    } else {
        let mut opts = crate::stack::telemetry_options(
            &config,
            args.http.as_deref(),
            args.token.as_deref(),
            args.record.as_deref(),
        )?;
        opts.world = world_info(&world);
        Some(opts)
    };
    println!(
        "world {}: start ({:.1}, {:.1}), goal ({:.1}, {:.1}), {:.1} m away; seed {}",
        world.name,
        world.start.x,
        world.start.y,
        world.goal.x,
        world.goal.y,
        world.start.pos().dist(world.goal),
        args.seed
    );
    let spec = RunSpec {
        world: world.clone(),
        config: config.clone(),
        seed: args.seed,
        faults: args.faults.clone(),
        telemetry,
        progress: Progress::of(true, args.trace_every),
        pace: (args.speed > 0.0).then_some(args.speed),
    };
    let report = if args.speed == 1.0 {
        simulate(spec, token).await?
    } else {
        // A paused clock needs a runtime of its own.
        tokio::task::spawn_blocking(move || -> anyhow::Result<SimReport> {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .start_paused(true)
                .build()?;
            rt.block_on(simulate(spec, token))
        })
        .await??
    };
    if let Some(path) = &args.svg {
        let caption = format!(
            "{} — {} after {:.1} s, path {:.1} m, min clearance {:.2} m, seed {}",
            world.name,
            report.result.result,
            report.result.time_s,
            report.result.path_m,
            report.result.min_clearance_m,
            report.result.seed
        );
        let svg = scout_sim::svg::render(&world, &report.path, &fp, &caption);
        std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))?;
    }
    println!("{}", serde_json::to_string(&report.result)?);
    Ok(ExitCode::from(report.result.exit_code()))
}
