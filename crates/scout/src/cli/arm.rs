//! `scout arm`: being written.
