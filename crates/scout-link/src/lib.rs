//! The host <-> ARM board protocol.
//!
//! # Layout
//! (being written)
#![cfg_attr(not(feature = "std"), no_std)]
