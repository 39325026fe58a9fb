//! 2D world, skid-steer kinematics and device models for simulation and benchmarks
//!
//! # Layout
//! (being written)
