//! Fuzzy free-space navigator and virtual-street speed control (spec §3-§4)
//!
//! # Layout
//! (being written)
