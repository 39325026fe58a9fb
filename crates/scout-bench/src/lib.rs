//! The benchmarks of `scout bench`: navigation on the BARN worlds and the scan-to-drive
//! latency of the whole stack. The binary's subcommand only parses the command line.
//!
//! # Layout
//! - `barn`: the BARN runner (every world through the simulation of `scout sim --speed 0`),
//!   its scores and its table.
//! - `latency`: the latency, CPU and memory harness over TCP loopback.
//! - `error`: [`BenchError`].

pub mod barn;
mod error;
pub mod latency;

pub use error::BenchError;
