//! The serial transport (tokio-serial).

use crate::ArmError;
use scout_types::io::{BoxDuplex, Connector};
use std::io;
use tokio_serial::SerialPortBuilderExt;

/// Opens the board's serial port (8N1, no flow control) at `baud`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SerialConnector {
    pub path: String,
    pub baud: u32,
}

impl SerialConnector {
    /// Parses `PATH` or `PATH@BAUD` (`/dev/ttyUSB0@115200`); `default_baud` when no `@`.
    pub fn parse(spec: &str, default_baud: u32) -> Result<Self, ArmError> {
        let bad = |reason: &str| ArmError::BadSerialSpec {
            spec: spec.to_owned(),
            reason: reason.to_owned(),
        };
        let (path, baud) = match spec.rsplit_once('@') {
            Some((path, baud)) => {
                let baud: u32 = baud
                    .parse()
                    .map_err(|_| bad(&format!("baud {baud:?} is not a number")))?;
                if baud == 0 {
                    return Err(bad("baud 0"));
                }
                (path, baud)
            }
            None => (spec, default_baud),
        };
        if path.is_empty() {
            return Err(bad("empty path"));
        }
        Ok(Self {
            path: path.to_owned(),
            baud,
        })
    }
}

impl Connector for SerialConnector {
    async fn connect(&self) -> io::Result<BoxDuplex> {
        let mut port = tokio_serial::new(&self.path, self.baud)
            .data_bits(tokio_serial::DataBits::Eight)
            .parity(tokio_serial::Parity::None)
            .stop_bits(tokio_serial::StopBits::One)
            .flow_control(tokio_serial::FlowControl::None)
            .open_native_async()
            .map_err(serial_error)?;
        // Another process on the same port would interleave bytes with ours.
        #[cfg(unix)]
        port.set_exclusive(true).map_err(serial_error)?;
        #[cfg(not(unix))]
        let _ = &mut port;
        Ok(Box::new(port))
    }

    fn describe(&self) -> String {
        format!("serial {}@{}", self.path, self.baud)
    }
}

/// Keeps the kind (not found, permission denied) so callers can tell them apart. The
/// caller names the port (`ArmError::Connect` carries `describe()`).
fn serial_error(e: tokio_serial::Error) -> io::Error {
    let kind = match e.kind {
        tokio_serial::ErrorKind::NoDevice => io::ErrorKind::NotFound,
        tokio_serial::ErrorKind::InvalidInput => io::ErrorKind::InvalidInput,
        tokio_serial::ErrorKind::Io(kind) => kind,
        _ => io::ErrorKind::Other,
    };
    io::Error::new(kind, e.description)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_path_and_baud() {
        let c = SerialConnector::parse("/dev/ttyUSB0@57600", 115_200).unwrap();
        assert_eq!((c.path.as_str(), c.baud), ("/dev/ttyUSB0", 57_600));
        let c = SerialConnector::parse("/dev/ttyACM1", 115_200).unwrap();
        assert_eq!(c.baud, 115_200);
        for bad in ["", "@9600", "/dev/x@fast", "/dev/x@0"] {
            let e = SerialConnector::parse(bad, 115_200).unwrap_err();
            assert_eq!(e.kind(), "bad-serial-spec", "{bad}");
        }
    }
}
