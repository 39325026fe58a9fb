//! The Scout application: one wiring of the actor stack, used by `scout run` (real devices),
//! `scout sim` and the benchmarks (emulated devices), and the system tests.
//!
//! # Layout
//! - `stack`: starts every actor for a config and a pair of device connectors.
//! - `sim`: `scout sim`, the stack against the simulated world.
//! - `run`: `scout run`, the stack against real devices, with pre-flight checks.
//! - `bench`: `scout bench barn|latency` (the BARN runner; `latency` delegates to [`latency`]).
//! - `latency`: the scan-to-drive latency, CPU and memory benchmark over TCP loopback.

pub mod bench;
pub mod latency;
pub mod run;
pub mod sim;
pub mod stack;
