//! ARM board link actor: serial/TCP transports, handshake, watchdog feeding, emulator
//!
//! # Layout
//! (being written)
