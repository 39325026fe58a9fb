//! `scout tim`: being written.
