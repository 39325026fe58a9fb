//! `scout bench latency`: being written.
