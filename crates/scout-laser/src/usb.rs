//! USB transport for a TiM3xx (0x19A2:0x5001) with nusb: claim interface 0 (detaching a
//! kernel driver first), bulk OUT 0x02 and bulk IN 0x81 with several IN transfers queued.
//!
//! The IN side is a byte stream (`nusb::io::EndpointRead`): the session's framer joins
//! telegrams split over transfers, so a telegram of an exact multiple of the packet size
//! (no zero-length packet) is no problem. A read never times out here: the session's reply
//! and staleness deadlines say when silence is an error. A disconnect ends the stream with
//! an error; the actor closes it and reopens the device with backoff. The interface is
//! released when the stream is dropped.

use scout_types::io::{BoxDuplex, Connector};
use std::io;
use std::pin::Pin;
use std::task::{Context, Poll};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};

/// SICK AG.
pub const VENDOR_ID: u16 = 0x19A2;
/// "TIM3XX" (a TiM5xx on its Micro-USB port too).
pub const PRODUCT_ID: u16 = 0x5001;
pub const INTERFACE: u8 = 0;
pub const EP_OUT: u8 = 0x02;
pub const EP_IN: u8 = 0x81;
/// Size of one IN transfer (rounded up by nusb to whole packets).
pub const IN_TRANSFER_SIZE: usize = 16 * 1024;
/// IN transfers kept queued, so the host controller always has a buffer to fill.
pub const IN_TRANSFERS: usize = 4;
/// The udev rule that gives the `plugdev` group access (shipped in the repository).
pub const UDEV_RULE: &str = "config/udev/99-sick-tim.rules";

/// Opens a TiM on USB, optionally the one with this serial number (the USB iSerial string,
/// the device serial in decimal).
#[derive(Debug, Clone, Default)]
pub struct UsbConnector {
    pub serial: Option<String>,
}

impl UsbConnector {
    /// From the `[laser] usb_serial` setting (empty = the first TiM found).
    pub fn from_serial(serial: &str) -> Self {
        Self {
            serial: (!serial.trim().is_empty()).then(|| serial.trim().to_owned()),
        }
    }
}

fn permission_hint(e: nusb::Error, what: &str) -> io::Error {
    if e.kind() == nusb::ErrorKind::PermissionDenied {
        io::Error::new(
            io::ErrorKind::PermissionDenied,
            format!(
                "{what}: permission denied. Install the udev rule: \
                 `sudo cp {UDEV_RULE} /etc/udev/rules.d/ && sudo udevadm control --reload && sudo udevadm trigger`, \
                 add yourself to `plugdev` (`sudo usermod -aG plugdev $USER`, then log in again), and re-plug the scanner \
                 (see docs/laser.md)"
            ),
        )
    } else {
        let kind = io::Error::from(e.clone()).kind();
        io::Error::new(kind, format!("{what}: {e}"))
    }
}

impl Connector for UsbConnector {
    async fn connect(&self) -> io::Result<BoxDuplex> {
        let devices: Vec<nusb::DeviceInfo> = nusb::list_devices()
            .await
            .map_err(|e| permission_hint(e, "listing USB devices"))?
            .filter(|d| d.vendor_id() == VENDOR_ID && d.product_id() == PRODUCT_ID)
            .collect();
        let found: Vec<String> = devices
            .iter()
            .map(|d| d.serial_number().unwrap_or("?").to_owned())
            .collect();
        let info = match &self.serial {
            Some(want) => devices
                .into_iter()
                .find(|d| d.serial_number().map(str::trim) == Some(want.as_str())),
            None => devices.into_iter().next(),
        };
        let Some(info) = info else {
            let which = match &self.serial {
                Some(s) => format!("with serial {s} "),
                None => String::new(),
            };
            return Err(io::Error::new(
                io::ErrorKind::NotFound,
                format!(
                    "no SICK TiM ({VENDOR_ID:04x}:{PRODUCT_ID:04x}) {which}on USB (found: {})",
                    if found.is_empty() {
                        "none".to_owned()
                    } else {
                        found.join(", ")
                    }
                ),
            ));
        };
        if self.serial.is_none() && found.len() > 1 {
            tracing::warn!(
                target: "scout_laser",
                "{} TiMs on USB ({}); using the first. Set laser.usb_serial to choose.",
                found.len(),
                found.join(", ")
            );
        }
        let what = format!(
            "USB {VENDOR_ID:04x}:{PRODUCT_ID:04x} at bus {} address {}",
            info.bus_id(),
            info.device_address()
        );
        let device = info.open().await.map_err(|e| permission_hint(e, &what))?;
        let interface = device
            .detach_and_claim_interface(INTERFACE)
            .await
            .map_err(|e| permission_hint(e, &format!("{what}: claiming interface {INTERFACE}")))?;
        let ep_in = interface
            .endpoint::<nusb::transfer::Bulk, nusb::transfer::In>(EP_IN)
            .map_err(|e| permission_hint(e, &format!("{what}: bulk IN {EP_IN:#04x}")))?;
        let ep_out = interface
            .endpoint::<nusb::transfer::Bulk, nusb::transfer::Out>(EP_OUT)
            .map_err(|e| permission_hint(e, &format!("{what}: bulk OUT {EP_OUT:#04x}")))?;
        tracing::info!(
            target: "scout_laser",
            "{what}: opened, packet size IN {} / OUT {}",
            ep_in.max_packet_size(),
            ep_out.max_packet_size()
        );
        let reader = ep_in
            .reader(IN_TRANSFER_SIZE)
            .with_num_transfers(IN_TRANSFERS);
        let writer = ep_out.writer(ep_out_buffer());
        Ok(Box::new(UsbStream {
            reader,
            writer,
            _interface: interface,
        }))
    }

    fn describe(&self) -> String {
        match &self.serial {
            Some(s) => format!("usb {VENDOR_ID:04x}:{PRODUCT_ID:04x} s/n {s}"),
            None => format!("usb {VENDOR_ID:04x}:{PRODUCT_ID:04x}"),
        }
    }
}

/// Requests are short; one transfer holds any of them.
fn ep_out_buffer() -> usize {
    4096
}

/// The bulk endpoints as one byte stream.
struct UsbStream {
    reader: nusb::io::EndpointRead<nusb::transfer::Bulk>,
    writer: nusb::io::EndpointWrite<nusb::transfer::Bulk>,
    /// Released (and the kernel driver left detached) when the stream is dropped.
    _interface: nusb::Interface,
}

impl AsyncRead for UsbStream {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        Pin::new(&mut self.reader).poll_read(cx, buf)
    }
}

impl AsyncWrite for UsbStream {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.writer).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.writer).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.writer).poll_shutdown(cx)
    }
}

/// The connector the `[laser]` section asks for: USB (with `usb_serial`) or TCP (`tcp_addr`,
/// `connect_timeout_s`). For `scout run` and other callers that decide at run time.
#[derive(Debug, Clone)]
pub enum LaserConnector {
    Usb(UsbConnector),
    Tcp(scout_types::io::TcpConnector),
}

impl LaserConnector {
    pub fn from_config(c: &scout_types::config::LaserConfig) -> Self {
        match c.transport {
            scout_types::config::LaserTransport::Usb => {
                Self::Usb(UsbConnector::from_serial(&c.usb_serial))
            }
            scout_types::config::LaserTransport::Tcp => Self::Tcp(scout_types::io::TcpConnector {
                addr: c.tcp_addr.clone(),
                timeout: std::time::Duration::try_from_secs_f64(c.connect_timeout_s)
                    .unwrap_or(std::time::Duration::from_secs(2)),
            }),
        }
    }
}

impl Connector for LaserConnector {
    async fn connect(&self) -> io::Result<BoxDuplex> {
        match self {
            Self::Usb(u) => u.connect().await,
            Self::Tcp(t) => t.connect().await,
        }
    }

    fn describe(&self) -> String {
        match self {
            Self::Usb(u) => u.describe(),
            Self::Tcp(t) => t.describe(),
        }
    }
}
