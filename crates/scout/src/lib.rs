//! The Scout application's subcommands over the actor stack of `scout-stack`.
//!
//! # Layout
//! - `sim`: `scout sim`, the stack against the simulated world.
//! - `run`: `scout run`, the stack against real devices, with pre-flight checks.
//! - `bench`: `scout bench barn|latency` (the BARN runner; `latency` delegates to [`latency`]).
//! - `latency`: the scan-to-drive latency, CPU and memory benchmark over TCP loopback.

pub mod bench;
pub mod latency;
pub mod run;
pub mod sim;
