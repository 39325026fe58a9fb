//! The BARN benchmark: every world through exactly the simulation of `scout sim --speed 0`
//! ([`scout_stack::run_world`]: the whole stack on virtual time, the same drivers and
//! protocols), one world per job across threads, with the BARN rules of `docs/barn/README.md`:
//! start and goal of the grid files, success within 1 m, a collision ends the run, 100 s
//! timeout on the clock that starts at the first 0.1 m of motion. Positioning and wheels are
//! exact unless `gps_noise` or `field` asks for the simulated field's errors.
//!
//! # Layout
//! - `profile`: the robot profile and the BARN configuration.
//! - `worlds`: the grid files of a folder and their official optimal times.
//! - `report`: per-world results, the summary, the score and the table.

mod profile;
mod report;
mod worlds;

pub use profile::{FieldErrors, apply_profile, barn_config, barn_config_with};
pub use report::{BarnSummary, WorldResult, score, table};

use crate::BenchError;
use scout_sim::World;
use scout_stack::{Progress, run_world_traced};
use scout_types::config::Config;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The BARN timeout, s on the motion clock.
const BARN_TIMEOUT_S: f64 = 100.0;
/// Time allowed before the first motion (GPS trust, start-up), s.
const STARTUP_ALLOWANCE_S: f64 = 20.0;
/// The robot profile used when none is given and this file exists.
const DEFAULT_PROFILE: &str = "config/robots/jackal.toml";

/// What a BARN run covers (the options of `scout bench barn`).
#[derive(Debug, Clone, Default)]
pub struct BarnOptions {
    /// Folder of grid files; `None`: `barn/worlds` in the fixtures folder.
    pub worlds: Option<PathBuf>,
    /// Robot profile; `None`: `config/robots/jackal.toml` if it exists.
    pub robot: Option<PathBuf>,
    /// Parallel jobs; `None`: the number of cores.
    pub jobs: Option<usize>,
    /// Write one picture per world into this folder.
    pub svg_dir: Option<PathBuf>,
    /// Instead of the files, this many generated BARN-like worlds.
    pub generate: Option<usize>,
    /// Seed of the generator and of the device models.
    pub seed: u64,
    /// Keep the GPS and compass error models on.
    pub gps_noise: bool,
    /// The field: wheel slip, GPS and compass errors, all as the config has them.
    pub field: bool,
    /// Only the first N worlds.
    pub limit: Option<usize>,
    /// Only the world of this name.
    pub only: Option<String>,
    /// What each run prints as it goes.
    pub progress: Progress,
}

/// A finished BARN run.
#[derive(Debug, Clone)]
pub struct BarnRun {
    pub summary: BarnSummary,
    /// Wall time of the runs, s.
    pub elapsed_s: f64,
}

/// Picks the worlds and the configuration as `opts` says and runs them all.
pub fn run(opts: &BarnOptions, config: Config) -> Result<BarnRun, BenchError> {
    let profile = opts.robot.clone().or_else(|| {
        let p = PathBuf::from(DEFAULT_PROFILE);
        p.exists().then_some(p)
    });
    let config = match &profile {
        Some(p) => apply_profile(&config, p)?,
        None => config,
    };
    let errors = FieldErrors {
        gps: opts.gps_noise || opts.field,
        slip: opts.field,
    };
    let config = barn_config_with(&config, errors);
    let (mut worlds, ots) = match opts.generate {
        Some(n) => (
            scout_sim::generate::generate_for(
                n,
                opts.seed,
                config.robot.length_m,
                config.robot.width_m,
            ),
            HashMap::new(),
        ),
        None => {
            let dir = opts
                .worlds
                .clone()
                .unwrap_or_else(|| scout_types::fixtures::root().join("barn/worlds"));
            (worlds::load_worlds(&dir)?, worlds::official_ot(&dir))
        }
    };
    if let Some(name) = &opts.only {
        worlds.retain(|w| &w.name == name);
        if worlds.is_empty() {
            return Err(BenchError::NoSuchWorld(name.clone()));
        }
    }
    if let Some(n) = opts.limit {
        worlds.truncate(n);
    }
    if let Some(d) = &opts.svg_dir {
        std::fs::create_dir_all(d).map_err(|source| BenchError::CreateDir {
            path: d.clone(),
            source,
        })?;
    }
    let jobs = opts
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let t0 = std::time::Instant::now();
    let summary = barn(
        worlds,
        &config,
        opts.seed,
        jobs,
        &ots,
        opts.svg_dir.as_deref(),
        opts.progress,
    );
    Ok(BarnRun {
        summary,
        elapsed_s: t0.elapsed().as_secs_f64(),
    })
}

/// Runs the BARN benchmark on `worlds` with `config` in `jobs` threads; `ots`: the optimal
/// time of a world by name (else its reference path at 2 m/s).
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
    BarnSummary::of(per.into_iter().map(|(_, r)| r).collect())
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
                stalls_detected: r.stalls.detected,
            }
        }
        Err(e) => {
            tracing::error!("{}: {}", world.name, error_chain(&e));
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
                stalls_detected: 0,
            }
        }
    }
}

/// An error and its sources, `: `-separated.
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut source = e.source();
    while let Some(c) = source {
        s.push_str(": ");
        s.push_str(&c.to_string());
        source = c.source();
    }
    s
}
