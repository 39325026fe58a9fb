//! The Scout binary: CLI, wiring of the actor stack, shutdown
//!
//! # Layout
//! (being written)
