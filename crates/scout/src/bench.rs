//! `scout bench barn|latency`.
//!
//! `barn` runs every BARN world through exactly the simulation of `scout sim --speed 0`
//! ([`scout_stack::run_world`]: the whole stack on virtual time, the same drivers and
//! protocols), one world per job across threads, with the BARN rules of `docs/barn.md`:
//! start and goal of the grid files, success within 1 m, a collision ends the run, 100 s
//! timeout on the clock that starts at the first 0.1 m of motion.

use anyhow::Context;
use scout_sim::World;
use scout_stack::{Progress, run_world_traced};
use scout_types::config::Config;
use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use tokio_util::sync::CancellationToken;

/// `scout bench` subcommands.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum BenchCmd {
    /// Navigation success, collisions, time and score on the BARN worlds
    Barn(BarnArgs),
    /// Scan-to-drive latency of the whole stack over TCP loopback
    Latency(LatencyArgs),
}

/// `scout bench barn` options.
#[derive(Debug, Clone, clap::Args)]
pub struct BarnArgs {
    /// Folder of BARN grid files [default: ../shared/fixtures/barn/worlds]
    #[arg(long, value_name = "DIR")]
    pub worlds: Option<PathBuf>,
    /// Robot profile (TOML with a [robot] section) [default: config/robots/jackal.toml if present]
    #[arg(long, value_name = "PROFILE")]
    pub robot: Option<PathBuf>,
    /// Parallel jobs [default: the number of cores]
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Write the summary and per-world results as JSON
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Write one picture per world into this folder
    #[arg(long, value_name = "DIR")]
    pub svg_dir: Option<PathBuf>,
    /// Instead of the files, N generated BARN-like worlds (with --seed)
    #[arg(long, value_name = "N")]
    pub generate: Option<usize>,
    /// Seed of the generator and of the device models
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Switch the GPS and compass error models on (default: exact positioning)
    #[arg(long)]
    pub gps_noise: bool,
    /// Only the first N worlds
    #[arg(long, value_name = "N")]
    pub limit: Option<usize>,
    /// Only the world of this name (e.g. world_86, gen_11_55)
    #[arg(long, value_name = "NAME")]
    pub only: Option<String>,
    /// Print each run's progress (behaviour and decision reason every simulated second);
    /// meant for one world (--only)
    #[arg(long)]
    pub progress: bool,
    /// Print a trace line every S simulated seconds instead (pose, v, ω, behaviour, reason;
    /// see `scout sim --trace-every`); meant for one world (--only)
    #[arg(long, value_name = "S", value_parser = crate::sim::parse_trace_period)]
    pub trace_every: Option<f64>,
}

/// `scout bench latency` options.
#[derive(Debug, Clone, clap::Args)]
pub struct LatencyArgs {
    /// Measure for this many seconds
    #[arg(long, default_value_t = 10)]
    pub seconds: u64,
    /// Print the result as JSON
    #[arg(long)]
    pub json: bool,
    /// Write the next scan as soon as the previous one's drive frame arrived (instead of 15 Hz)
    #[arg(long)]
    pub burst: bool,
    /// Without the dashboard client (by default one reads the telemetry WebSocket)
    #[arg(long)]
    pub no_dashboard: bool,
    /// Measure the machine's floor instead of Scout: a forwarder that answers each scan with a
    /// fixed drive frame at once, through the same loopback sockets and thread wake-ups
    #[arg(long)]
    pub floor: bool,
}

/// The BARN timeout, s on the motion clock.
const BARN_TIMEOUT_S: f64 = 100.0;
/// Time allowed before the first motion (GPS trust, start-up), s.
const STARTUP_ALLOWANCE_S: f64 = 20.0;

/// One world's result.
#[derive(Debug, Clone, Serialize)]
pub struct WorldResult {
    pub world: String,
    pub result: &'static str,
    /// The BARN clock (from the first 0.1 m of motion), s.
    pub time_s: Option<f64>,
    pub optimal_time_s: Option<f64>,
    pub score: f64,
    pub score_4ot: f64,
    pub path_m: f64,
    pub min_clearance_m: f64,
    pub distance_to_goal_m: f64,
}

/// The summary.
#[derive(Debug, Clone, Serialize)]
pub struct BarnSummary {
    pub worlds: usize,
    pub success: f64,
    pub collision: f64,
    pub timeout: f64,
    pub mean_time_s: Option<f64>,
    pub score: f64,
    pub score_4ot: f64,
    pub per_world: Vec<WorldResult>,
}

/// The robot profile applied to a config: the sections the profile file has.
pub fn apply_profile(config: &Config, profile: &Path) -> anyhow::Result<Config> {
    let text = std::fs::read_to_string(profile)
        .with_context(|| format!("reading {}", profile.display()))?;
    scout_sim::profile::apply(config, &text, &profile.display().to_string())
        .map_err(anyhow::Error::msg)
}

/// The BARN configuration: exact positioning unless `gps_noise`.
pub fn barn_config(config: &Config, gps_noise: bool) -> Config {
    let mut c = config.clone();
    if !gps_noise {
        c.sim.gps_noise = false;
        c.sim.compass_noise_deg = 0.0;
        c.sim.compass_bias_per_amp_deg = 0.0;
        c.gps.declination_deg = c.sim.declination_deg;
    }
    // Stop inside the 1 m success radius.
    c.gps.arrival_radius_m = c.gps.arrival_radius_m.min(0.5);
    c
}

/// Score of one run: success · OT / clip(T, k·OT, 8·OT).
pub fn score(success: bool, t: f64, ot: f64, k: f64) -> f64 {
    if !success || ot <= 0.0 {
        return 0.0;
    }
    ot / t.clamp(k * ot, 8.0 * ot)
}

fn official_ot(worlds_dir: &Path) -> HashMap<String, f64> {
    let Some(index) = worlds_dir.parent().map(|p| p.join("index.csv")) else {
        return HashMap::new();
    };
    let Ok(text) = std::fs::read_to_string(index) else {
        return HashMap::new();
    };
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Some((format!("world_{}", f.first()?), f.get(5)?.parse().ok()?))
        })
        .collect()
}

/// Runs the BARN benchmark on `worlds` with `config` in `jobs` threads.
pub fn barn(
    worlds: Vec<World>,
    config: &Config,
    seed: u64,
    jobs: usize,
    ots: &HashMap<String, f64>,
    svg_dir: Option<&Path>,
    progress: Progress,
) -> BarnSummary {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, WorldResult)>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(world) = worlds.get(i) else { break };
                    let r = run_one(world, config, seed, ots, svg_dir, progress);
                    if let Ok(mut v) = results.lock() {
                        v.push((i, r));
                    }
                }
            });
        }
    });
    let mut per: Vec<(usize, WorldResult)> = results.into_inner().unwrap_or_default();
    per.sort_by_key(|(i, _)| *i);
    let per_world: Vec<WorldResult> = per.into_iter().map(|(_, r)| r).collect();
    let n = per_world.len().max(1) as f64;
    let count = |r: &str| per_world.iter().filter(|w| w.result == r).count() as f64 / n;
    let times: Vec<f64> = per_world
        .iter()
        .filter(|w| w.result == "reached")
        .filter_map(|w| w.time_s)
        .collect();
    BarnSummary {
        worlds: per_world.len(),
        success: count("reached"),
        collision: count("collision"),
        timeout: count("timeout"),
        mean_time_s: (!times.is_empty()).then(|| times.iter().sum::<f64>() / times.len() as f64),
        score: per_world.iter().map(|w| w.score).sum::<f64>() / n,
        score_4ot: per_world.iter().map(|w| w.score_4ot).sum::<f64>() / n,
        per_world,
    }
}

fn run_one(
    world: &World,
    config: &Config,
    seed: u64,
    ots: &HashMap<String, f64>,
    svg_dir: Option<&Path>,
    progress: Progress,
) -> WorldResult {
    let ot = ots
        .get(&world.name)
        .copied()
        .or(world.reference_path_m.map(|m| m / 2.0));
    let report = run_world_traced(
        world.clone(),
        config.clone(),
        seed,
        Vec::new(),
        BARN_TIMEOUT_S + STARTUP_ALLOWANCE_S,
        progress,
    );
    let fp = scout_sim::geom::Footprint::from_config(&config.robot);
    match report {
        Ok(rep) => {
            let r = &rep.result;
            let t = r.motion_time_s;
            let (result, success) = match r.result {
                "reached"
                    if t.is_some_and(|t| t <= BARN_TIMEOUT_S)
                        && r.distance_to_goal_m <= world.goal_radius + 1e-6 =>
                {
                    ("reached", true)
                }
                "collision" => ("collision", false),
                _ => ("timeout", false),
            };
            let (s2, s4) = match (t, ot) {
                (Some(t), Some(ot)) => (score(success, t, ot, 2.0), score(success, t, ot, 4.0)),
                _ => (0.0, 0.0),
            };
            if let Some(dir) = svg_dir {
                let caption = format!(
                    "{}: {result} {}, score {s2:.3}",
                    world.name,
                    t.map(|t| format!("after {t:.1} s")).unwrap_or_default()
                );
                let svg = scout_sim::svg::render(world, &rep.path, &fp, &caption);
                let _ = std::fs::write(dir.join(format!("{}.svg", world.name)), svg);
            }
            WorldResult {
                world: world.name.clone(),
                result,
                time_s: t,
                optimal_time_s: ot,
                score: s2,
                score_4ot: s4,
                path_m: r.path_m,
                min_clearance_m: r.min_clearance_m,
                distance_to_goal_m: r.distance_to_goal_m,
            }
        }
        Err(e) => {
            tracing::error!("{}: {e:#}", world.name);
            WorldResult {
                world: world.name.clone(),
                result: "error",
                time_s: None,
                optimal_time_s: ot,
                score: 0.0,
                score_4ot: 0.0,
                path_m: 0.0,
                min_clearance_m: 0.0,
                distance_to_goal_m: f64::NAN,
            }
        }
    }
}

fn load_worlds(dir: &Path) -> anyhow::Result<Vec<World>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    // world_2 before world_10.
    paths.sort_by_key(|p| {
        let stem = p
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .to_owned();
        let n: Option<u64> = stem.rsplit('_').next().and_then(|n| n.parse().ok());
        (n, stem)
    });
    paths
        .iter()
        .map(|p| World::load(p).map_err(anyhow::Error::from))
        .collect()
}

/// `scout bench`.
pub async fn run(
    cmd: BenchCmd,
    config: Config,
    token: CancellationToken,
) -> anyhow::Result<ExitCode> {
    match cmd {
        BenchCmd::Barn(args) => {
            let _ = token;
            tokio::task::spawn_blocking(move || run_barn(args, config)).await?
        }
        BenchCmd::Latency(args) => crate::latency::run(args, config, token).await,
    }
}

fn run_barn(args: BarnArgs, config: Config) -> anyhow::Result<ExitCode> {
    let profile = args.robot.clone().or_else(|| {
        let p = PathBuf::from("config/robots/jackal.toml");
        p.exists().then_some(p)
    });
    let config = match &profile {
        Some(p) => apply_profile(&config, p)?,
        None => config,
    };
    let config = barn_config(&config, args.gps_noise);
    let (mut worlds, ots) = match args.generate {
        Some(n) => (
            scout_sim::generate::generate_for(
                n,
                args.seed,
                config.robot.length_m,
                config.robot.width_m,
            ),
            HashMap::new(),
        ),
        None => {
            let dir = args
                .worlds
                .clone()
                .unwrap_or_else(|| scout_types::fixtures::root().join("barn/worlds"));
            (load_worlds(&dir)?, official_ot(&dir))
        }
    };
    if let Some(name) = &args.only {
        worlds.retain(|w| &w.name == name);
        if worlds.is_empty() {
            anyhow::bail!("no world named {name} (--only)");
        }
    }
    if let Some(n) = args.limit {
        worlds.truncate(n);
    }
    if let Some(d) = &args.svg_dir {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let t0 = std::time::Instant::now();
    let summary = barn(
        worlds,
        &config,
        args.seed,
        jobs,
        &ots,
        args.svg_dir.as_deref(),
        Progress::of(args.progress, args.trace_every),
    );
    println!(
        "{:<14} {:<10} {:>8} {:>7} {:>7} {:>8}",
        "world", "result", "time_s", "OT_s", "score", "path_m"
    );
    for w in &summary.per_world {
        println!(
            "{:<14} {:<10} {:>8} {:>7} {:>7.3} {:>8.2}",
            w.world,
            w.result,
            w.time_s.map_or("-".into(), |t| format!("{t:.1}")),
            w.optimal_time_s.map_or("-".into(), |t| format!("{t:.2}")),
            w.score,
            w.path_m
        );
    }
    println!(
        "{} worlds in {:.1} s: success {:.3}, collision {:.3}, timeout {:.3}, mean time {}, score {:.3} (2·OT clip), {:.3} (4·OT clip)",
        summary.worlds,
        t0.elapsed().as_secs_f64(),
        summary.success,
        summary.collision,
        summary.timeout,
        summary
            .mean_time_s
            .map_or("-".into(), |t| format!("{t:.1} s")),
        summary.score,
        summary.score_4ot
    );
    if let Some(p) = &args.json {
        std::fs::write(p, serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn score_clips() {
        assert_eq!(score(false, 10.0, 5.0, 2.0), 0.0);
        assert_eq!(score(true, 5.0, 5.0, 2.0), 0.5);
        assert_eq!(score(true, 20.0, 5.0, 2.0), 0.25);
        assert_eq!(score(true, 100.0, 5.0, 2.0), 0.125);
        assert_eq!(score(true, 10.0, 5.0, 4.0), 0.25);
    }
}
