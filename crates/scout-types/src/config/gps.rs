//! `[gps]`: GPS input, fix acceptance and the goal navigator. Owned by `scout-gps`.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

/// Where NMEA comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GpsSource {
    /// Passed through by the ARM board on its link.
    #[default]
    Link,
    /// A receiver on a serial port of the main computer.
    Serial,
    /// A gpsd daemon (`gpsd_addr`), asked for the receiver's raw NMEA.
    Gpsd,
}

/// Where the declination (magnetic to true north) comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeclinationSource {
    /// `declination_deg` when it is not 0; at 0 (not configured) the variation the receiver
    /// reports in RMC, 0 while it reports none.
    #[default]
    Auto,
    /// Always `declination_deg`, also when it is 0 (a robot on the agonic line).
    Config,
    /// Always the receiver's RMC variation; `declination_deg` while it reports none.
    Receiver,
}

/// The declination to apply to the compass, deg east positive: `configured` is
/// `gps.declination_deg`, `receiver_deg` the magnetic variation the receiver last reported in
/// RMC (`None` when it reports none). Under [`DeclinationSource::Auto`] a configured 0 means
/// "not configured", so every config from before the receiver's variation was read (they all
/// hold a number, 0 by default) keeps the declination it gave, unless that was 0.
pub fn declination_deg(
    source: DeclinationSource,
    configured: f64,
    receiver_deg: Option<f64>,
) -> f64 {
    let receiver = receiver_deg.filter(|d| d.is_finite() && d.abs() <= 180.0);
    match source {
        DeclinationSource::Config => configured,
        DeclinationSource::Auto if configured != 0.0 => configured,
        DeclinationSource::Auto => receiver.unwrap_or(0.0),
        DeclinationSource::Receiver => receiver.unwrap_or(configured),
    }
}

/// How bearing and distance are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Geodesy {
    /// Geodesic on the WGS84 ellipsoid (exact at any distance).
    #[default]
    Ellipsoid,
    /// Local east-north plane around the robot (fast; fine below a few km).
    Plane,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpsParams {
    pub source: GpsSource,
    /// Serial port of the receiver (source = "serial").
    pub serial_path: String,
    pub serial_baud: u32,
    /// gpsd's address, host:port (source = "gpsd").
    pub gpsd_addr: String,
    pub geodesy: Geodesy,
    /// Magnetic declination, degrees, east positive. 0 is "not configured" under
    /// `declination_source = "auto"`: the receiver's RMC variation applies instead.
    pub declination_deg: f64,
    /// Whether `declination_deg` or the receiver's RMC variation applies to the compass.
    pub declination_source: DeclinationSource,
    /// Compass mount offset, degrees, added to the heading.
    pub mount_offset_deg: f64,
    /// A waypoint is reached within this radius, m.
    pub arrival_radius_m: f64,
    /// Fewest satellites for a fix to count.
    pub min_satellites: u32,
    /// Highest HDOP for a fix to count.
    pub max_hdop: f64,
    /// Good fixes in a row (seconds of epochs) before the position is trusted, s.
    pub trust_after_s: f64,
    /// Bad epochs in a row before trust is withdrawn, s.
    pub distrust_after_s: f64,
    /// A jump implying more than this speed is rejected, m/s.
    pub max_jump_speed_mps: f64,
    /// A fix older than this is no longer used for navigation, s.
    pub max_fix_age_s: f64,
}

impl Default for GpsParams {
    fn default() -> Self {
        Self {
            source: GpsSource::Link,
            serial_path: "/dev/ttyACM0".into(),
            serial_baud: 9600,
            gpsd_addr: "127.0.0.1:2947".into(),
            geodesy: Geodesy::Ellipsoid,
            declination_deg: 0.0,
            declination_source: DeclinationSource::Auto,
            mount_offset_deg: 0.0,
            arrival_radius_m: 1.5,
            min_satellites: 6,
            max_hdop: 2.5,
            trust_after_s: 3.0,
            distrust_after_s: 2.0,
            max_jump_speed_mps: 5.0,
            max_fix_age_s: 2.0,
        }
    }
}

impl GpsParams {
    /// The declination to apply to the compass, deg east positive, given the magnetic
    /// variation the receiver last reported: see [`declination_deg`].
    pub fn declination(&self, receiver_deg: Option<f64>) -> f64 {
        declination_deg(self.declination_source, self.declination_deg, receiver_deg)
    }

    pub(super) fn check(&self, issues: &mut Vec<ConfigIssue>) {
        if let Err(message) = check_host_port(&self.gpsd_addr) {
            issues.push(ConfigIssue::Invalid {
                key: "gps.gpsd_addr".into(),
                message: format!(
                    "{:?} {message}; expected host:port like 127.0.0.1:2947, [::1]:2947 or \
                     gpsd.local:2947",
                    self.gpsd_addr
                ),
            });
        }
    }
}

/// `host:port` as a TCP connect takes it: an IP address, `[IPv6]`, or a host name, and a
/// port from 1. A name is resolved when connecting, so it is only checked for its form here.
fn check_host_port(addr: &str) -> Result<(), &'static str> {
    if addr.parse::<std::net::SocketAddr>().is_ok() {
        return Ok(());
    }
    let Some((host, port)) = addr.rsplit_once(':') else {
        return Err("has no port");
    };
    match port.parse::<u16>() {
        Ok(0) | Err(_) => return Err("has no port from 1 to 65535"),
        Ok(_) => {}
    }
    let name = |label: &str| {
        !label.is_empty()
            && label.len() <= 63
            && label
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-')
            && !label.starts_with('-')
            && !label.ends_with('-')
    };
    if host.is_empty() || host.len() > 253 || !host.split('.').all(name) {
        return Err("is not a host name or IP address with a port");
    }
    Ok(())
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "gps.serial_baud",
        min: 1200.0,
        max: 921600.0,
        unit: "baud",
        doc: "receiver baud rate",
        live: false,
    },
    ParamSpec {
        key: "gps.declination_deg",
        min: -180.0,
        max: 180.0,
        unit: "deg",
        doc: "magnetic declination, east positive",
        live: true,
    },
    ParamSpec {
        key: "gps.mount_offset_deg",
        min: -180.0,
        max: 180.0,
        unit: "deg",
        doc: "compass mount offset",
        live: true,
    },
    ParamSpec {
        key: "gps.arrival_radius_m",
        min: 0.1,
        max: 100.0,
        unit: "m",
        doc: "waypoint reached within this radius",
        live: true,
    },
    ParamSpec {
        key: "gps.min_satellites",
        min: 0.0,
        max: 64.0,
        unit: "",
        doc: "fewest satellites for a usable fix",
        live: true,
    },
    ParamSpec {
        key: "gps.max_hdop",
        min: 0.5,
        max: 50.0,
        unit: "",
        doc: "highest HDOP for a usable fix",
        live: true,
    },
    ParamSpec {
        key: "gps.trust_after_s",
        min: 0.0,
        max: 60.0,
        unit: "s",
        doc: "good epochs in a row before trusting",
        live: true,
    },
    ParamSpec {
        key: "gps.distrust_after_s",
        min: 0.0,
        max: 60.0,
        unit: "s",
        doc: "bad epochs in a row before distrusting",
        live: true,
    },
    ParamSpec {
        key: "gps.max_jump_speed_mps",
        min: 0.5,
        max: 100.0,
        unit: "m/s",
        doc: "reject jumps implying a faster speed",
        live: true,
    },
    ParamSpec {
        key: "gps.max_fix_age_s",
        min: 0.1,
        max: 60.0,
        unit: "s",
        doc: "oldest fix still used",
        live: true,
    },
];

#[cfg(test)]
mod tests {
    use crate::config::{Config, ConfigIssue};

    fn issues_for(addr: &str) -> Vec<ConfigIssue> {
        let mut c = Config::default();
        c.gps.gpsd_addr = addr.into();
        c.check()
    }

    #[test]
    fn the_receivers_variation_applies_only_where_no_declination_is_configured() {
        use crate::config::{DeclinationSource as S, declination_deg as d};
        // auto: 0 is "not configured", so the receiver's (or 0 while it reports none).
        assert_eq!(d(S::Auto, 0.0, Some(-2.6)), -2.6);
        assert_eq!(d(S::Auto, 0.0, None), 0.0);
        // A configured number wins, as it did before the receiver's variation was read.
        assert_eq!(d(S::Auto, 2.5, Some(-2.6)), 2.5);
        assert_eq!(d(S::Config, 0.0, Some(-2.6)), 0.0);
        assert_eq!(d(S::Receiver, 2.5, Some(-2.6)), -2.6);
        assert_eq!(d(S::Receiver, 2.5, None), 2.5);
        // A variation that is no angle is no variation.
        assert_eq!(d(S::Auto, 0.0, Some(f64::NAN)), 0.0);
        assert_eq!(d(S::Receiver, 1.0, Some(400.0)), 1.0);
        let c = Config::default();
        assert_eq!(c.gps.declination_source, S::Auto);
        assert_eq!(c.gps.declination(Some(11.6)), 11.6);
    }

    #[test]
    fn gpsd_addresses_of_every_form_are_accepted() {
        for addr in [
            "127.0.0.1:2947",
            "[::1]:2947",
            "localhost:2947",
            "gpsd.local:2947",
            "rover-2.lan:10000",
        ] {
            assert_eq!(issues_for(addr), [], "{addr}");
        }
    }

    #[test]
    fn a_bad_gpsd_address_is_refused_by_key_with_the_form_expected() {
        for (addr, why) in [
            ("127.0.0.1", "has no port"),
            ("localhost:0", "has no port from 1 to 65535"),
            ("localhost:gpsd", "has no port from 1 to 65535"),
            (":2947", "is not a host name"),
            ("gps d:2947", "is not a host name"),
            ("-gpsd:2947", "is not a host name"),
        ] {
            let issues = issues_for(addr);
            assert_eq!(issues.len(), 1, "{addr}: {issues:?}");
            assert_eq!(issues[0].key(), "gps.gpsd_addr");
            let text = issues[0].to_string();
            assert!(
                text.starts_with(&format!("gps.gpsd_addr: {addr:?} {why}")),
                "{text}"
            );
            assert!(text.contains("like 127.0.0.1:2947"), "{text}");
        }
    }
}
