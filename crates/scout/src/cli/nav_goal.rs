//! `scout nav_goal`: being written.
