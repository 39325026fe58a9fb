//! `scout sim`: the whole stack against the simulated world ([`scout_stack::simulate`]).
//!
//! Time: `--speed 1` runs in real time on the caller's runtime. Any other speed runs on a
//! current-thread runtime with a paused clock in a thread of its own: `--speed 0` as fast as
//! possible (deterministic for a `--seed`), `--speed X` paced to X times real time.
//!
//! End: a headless run ends at the world's goal. With a dashboard the user may set the next
//! goal, so the run goes on until Ctrl-C (or `--timeout`, a collision); see [`run_end`].

use anyhow::Context;
use scout_sim::geom::Footprint;
use scout_sim::{Fault, Outcome, World};
use scout_stack::{Progress, Recording, RunSpec, SimReport, SimResult, simulate, world_info};
use scout_telemetry::RecordTarget;
use scout_types::config::Config;
use std::path::PathBuf;
use std::process::ExitCode;
use tokio_util::sync::CancellationToken;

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
    /// Give up after this many seconds of simulated time [default: sim.timeout_s with
    /// --headless; none with a dashboard, where the run waits for the next goal until Ctrl-C]
    #[arg(long, value_name = "S")]
    pub timeout: Option<f64>,
    /// Inject a fault, KIND@T[+DURATION][:ARG] (repeatable). Kinds: laser-unplug,
    /// laser-garbage, link-drop, gps-outage, gps-jump (ARG metres), compass-bias (ARG degrees),
    /// stall (the wheels held)
    #[arg(long = "fault", value_name = "FAULT", value_parser = parse_fault)]
    pub faults: Vec<Fault>,
    /// Write a picture of the world, the path driven and the goal
    #[arg(long, value_name = "FILE")]
    pub svg: Option<PathBuf>,
    /// Fly this mission file (GPX, GeoJSON or TOML; docs/operations.md, "Planning a
    /// mission") instead of the world's goal; its last waypoint becomes the goal
    #[arg(long, value_name = "FILE")]
    pub mission: Option<PathBuf>,
    /// Fly the --mission even when its first waypoint is farther than mission.max_leg_m
    /// from the robot's start
    #[arg(long)]
    pub yes: bool,
    /// Seed of every random model (noise, dropouts, GPS errors)
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Dashboard address [default: telemetry.http_bind]
    #[arg(long, value_name = "ADDR")]
    pub http: Option<String>,
    /// Dashboard bearer token [default: telemetry.token]
    #[arg(long)]
    pub token: Option<String>,
    /// Record this run to one MCAP file, for `scout replay` and Foxglove (also with --headless
    /// and --speed 0) [default: with a dashboard, a file per run in record.dir when
    /// record.enabled; without one, no recording]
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

fn parse_fault(s: &str) -> Result<Fault, String> {
    s.parse()
        .map_err(|e: scout_sim::fault::FaultError| e.to_string())
}

/// What ends a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunEnd {
    /// The run ends when the robot is at the world's goal.
    pub at_goal: bool,
    /// Simulated seconds after which the run is a timeout (`sim.timeout_s`).
    pub timeout_s: f64,
}

/// What ends a run: a headless one ends at the goal, or after `timeout` (default the config's
/// `sim.timeout_s`). With a dashboard the world's goal is only the first one: the robot waits
/// there for the next, and the run ends on Ctrl-C, or after an explicit `timeout`; without one
/// the limit is the largest `sim.timeout_s` there is (over eleven days of simulated time).
pub fn run_end(dashboard: bool, timeout: Option<f64>, config_timeout_s: f64) -> RunEnd {
    let no_limit = scout_types::config::spec("sim.timeout_s").map_or(config_timeout_s, |s| s.max);
    RunEnd {
        at_goal: !dashboard,
        timeout_s: match (dashboard, timeout) {
            (_, Some(t)) => t,
            (false, None) => config_timeout_s,
            (true, None) => no_limit.max(config_timeout_s),
        },
    }
}

/// The exit status of a result.
fn exit_code(result: &SimResult) -> u8 {
    match result.outcome() {
        Some(Outcome::Reached) => EXIT_REACHED,
        Some(Outcome::Collision) => EXIT_COLLISION,
        Some(Outcome::Timeout) => EXIT_TIMEOUT,
        None => EXIT_INTERRUPTED,
    }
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
    if let Some(t) = args.timeout
        && !(t.is_finite() && t > 0.0)
    {
        eprintln!("error: --timeout {t} must be a positive number of seconds");
        return Ok(ExitCode::from(EXIT_BAD_INPUT));
    }
    let mission = match &args.mission {
        None => None,
        Some(path) => {
            let plan = match super::mission::load(path, &config) {
                Ok(p) => p,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    return Ok(ExitCode::from(EXIT_BAD_INPUT));
                }
            };
            println!("{}", super::mission::describe(&plan, path));
            let start = world.datum.geo_point(world.start.pos());
            if let Some(start) = start
                && !args.yes
                && let Err(why) = super::mission::check_first_leg(&plan, start, &config)
            {
                eprintln!("error: mission refused: {why}");
                return Ok(ExitCode::from(EXIT_BAD_INPUT));
            }
            Some(super::mission::mission(&plan))
        }
    };
    let fp = Footprint::from_config(&config.robot);
    let at_start = fp.at(&world.start);
    // A stump under the start would hold the wheels from the first step on.
    let under = if world.collides(&at_start) {
        Some("an obstacle")
    } else {
        world.stump_under(&at_start).map(|_| "a [[stump]]")
    };
    if let Some(what) = under {
        eprintln!(
            "error: {}: the robot ({} × {} m) overlaps {what} at its start",
            world.name, config.robot.length_m, config.robot.width_m
        );
        return Ok(ExitCode::from(EXIT_BAD_INPUT));
    }
    // The simulated receiver reports the world's declination as its magnetic variation.
    let applied = config.gps.declination(Some(config.sim.declination_deg));
    if applied != config.sim.declination_deg {
        tracing::info!(
            "the simulated world's declination is {}° (sim.declination_deg), the stack applies {}° \
             (gps.declination_deg, gps.declination_source): the compass will be off by the \
             difference",
            config.sim.declination_deg,
            applied
        );
    }
    let telemetry = if args.headless || args.speed == 0.0 {
        if !args.headless {
            tracing::info!("--speed 0 runs headless (no dashboard)");
        }
        None
    } else {
        let mut opts = scout_stack::telemetry_options(
            &config,
            args.http.as_deref(),
            args.token.as_deref(),
            args.record.as_deref(),
        )?;
        opts.world = world_info(&world);
        Some(opts)
    };
    // Without a dashboard the stack records by itself, but only when asked: a headless run is
    // usually a test or a benchmark, and record.enabled is meant for the robot.
    let record = match (&telemetry, &args.record) {
        (None, Some(path)) => Some(Recording {
            target: RecordTarget::File(path.clone()),
            max_file_bytes: scout_telemetry::TelemetryOptions::from_config(&config)?.max_file_bytes,
        }),
        _ => None,
    };
    let end = run_end(telemetry.is_some(), args.timeout, config.sim.timeout_s);
    config.sim.timeout_s = end.timeout_s;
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
    if !end.at_goal {
        println!(
            "with a dashboard the run goes on after the goal: set the next one there; Ctrl-C ends it"
        );
    }
    let spec = RunSpec {
        world: world.clone(),
        config: config.clone(),
        seed: args.seed,
        faults: args.faults.clone(),
        telemetry,
        record,
        progress: Progress::of(true, args.trace_every),
        pace: (args.speed > 0.0).then_some(args.speed),
        stop_at_goal: end.at_goal,
        mission,
    };
    let report = if args.speed == 1.0 {
        simulate(spec, token).await?
    } else {
        // A paused clock needs a runtime of its own.
        tokio::task::spawn_blocking(move || -> anyhow::Result<SimReport> {
            let rt = scout_stack::paused_runtime()?;
            Ok(rt.block_on(simulate(spec, token))?)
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
    Ok(ExitCode::from(exit_code(&report.result)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_headless_run_ends_at_the_goal_or_the_configured_timeout() {
        assert_eq!(
            run_end(false, None, 300.0),
            RunEnd {
                at_goal: true,
                timeout_s: 300.0
            }
        );
        assert_eq!(
            run_end(false, Some(20.0), 300.0),
            RunEnd {
                at_goal: true,
                timeout_s: 20.0
            }
        );
    }

    #[test]
    fn a_dashboard_run_waits_for_the_next_goal_until_interrupted() {
        let end = run_end(true, None, 300.0);
        assert!(!end.at_goal);
        // Far beyond the headless default, and still a value the config would accept.
        let spec = scout_types::config::spec("sim.timeout_s").expect("sim.timeout_s has a spec");
        assert_eq!(end.timeout_s, spec.max);
        assert!(end.timeout_s > 24.0 * 3600.0);
    }

    #[test]
    fn an_explicit_timeout_limits_a_dashboard_run_too() {
        assert_eq!(
            run_end(true, Some(60.0), 300.0),
            RunEnd {
                at_goal: false,
                timeout_s: 60.0
            }
        );
    }
}
