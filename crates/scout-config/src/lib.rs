//! Layered configuration loading (defaults < TOML < env < --set) with validation
//!
//! # Layout
//! (being written)
