//! Web dashboard, Foxglove WebSocket and MCAP recording
//!
//! # Layout
//! (being written)
