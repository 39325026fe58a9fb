//! Subsumption arbiter, footprint safety layer and drive shaping (spec §6)
//!
//! # Layout
//! (being written)
