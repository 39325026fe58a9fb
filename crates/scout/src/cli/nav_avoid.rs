//! `scout nav_avoid`: being written.
