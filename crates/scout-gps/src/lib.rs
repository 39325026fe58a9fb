//! NMEA ingestion, fix acceptance and the GPS goal navigator (spec §5)
//!
//! # Layout
//! (being written)
