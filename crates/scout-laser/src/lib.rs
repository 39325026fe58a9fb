//! SICK TiM driver: CoLa A/B, LMDscandata, USB (nusb) and TCP, device emulator
//!
//! # Layout
//! (being written)
