//! The command-line tools of the `scout` binary, one module per subcommand. Each is a thin
//! shell over library functions of the crate that owns the logic (`scout_stack`,
//! `scout_bench`, `scout_laser`, `scout_gps`, ...), so that tests and the tools run the same code.
//!
//! # Layout
//! - `run`: `scout run`, the stack (`scout-stack`) on the real devices, with pre-flight checks.
//! - `sim`: `scout sim`, the stack against the simulated world.
//! - `mission`: `--mission FILE` of both (the file through `scout-mission`, the first-leg
//!   check against `mission.max_leg_m`).
//! - `replay`: `scout replay`, a recording through the same cores again (`scout-replay`).
//! - `bench`: `scout bench barn|latency` (the benchmarks live in `scout-bench`).
//! - `config`: `scout config check|show` (layered loading lives in `scout-config`).
//! - `tim`: `scout tim decode|probe|stream` (SICK TiM3xx).
//! - `arm`: `scout arm probe` (the ARM board link).
//! - `nmea`: `scout nmea check` (NMEA logs through the GPS ingestion).
//! - `nav_avoid`: `scout nav avoid` (the fuzzy navigator on scans from a file).
//! - `nav_goal`: `scout nav goal` (bearing, distance and goal direction).

pub mod arm;
pub mod bench;
pub mod config;
pub mod mission;
pub mod nav_avoid;
pub mod nav_goal;
pub mod nmea;
pub mod replay;
pub mod run;
pub mod sim;
pub mod tim;
