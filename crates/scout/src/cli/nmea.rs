//! `scout nmea`: being written.
