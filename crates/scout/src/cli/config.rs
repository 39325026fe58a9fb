//! `scout config`: being written.
