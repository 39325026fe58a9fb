//! Transports, as the actors see them: something that, asked to connect, yields a byte stream.
//!
//! Why a trait: the laser and ARM actors must be the *same code* on the robot (USB, serial,
//! TCP), in the simulator (emulated devices on TCP loopback or in-memory pipes) and in tests
//! (`tokio_test::io` scripts). The actor owns reconnecting and backoff; a [`Connector`] only
//! opens one connection.

use std::future::Future;
use std::io;
use std::net::SocketAddr;
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::sync::{Mutex, mpsc};

/// A bidirectional byte stream.
pub trait Duplex: AsyncRead + AsyncWrite + Unpin + Send + 'static {}
impl<T: AsyncRead + AsyncWrite + Unpin + Send + 'static> Duplex for T {}

/// A boxed [`Duplex`].
pub type BoxDuplex = Box<dyn Duplex>;

/// Opens one connection to a device.
pub trait Connector: Send + Sync + 'static {
    /// Opens a connection. Errors are reported and retried by the actor with backoff.
    fn connect(&self) -> impl Future<Output = io::Result<BoxDuplex>> + Send;
    /// A short description for logs and health ("tcp 127.0.0.1:2112", "usb 19a2:5001").
    fn describe(&self) -> String;
}

/// TCP client with a connect timeout (the seed's non-blocking `connect` + `select`).
#[derive(Debug, Clone)]
pub struct TcpConnector {
    pub addr: String,
    pub timeout: Duration,
}

impl Connector for TcpConnector {
    async fn connect(&self) -> io::Result<BoxDuplex> {
        let addrs: Vec<SocketAddr> = tokio::net::lookup_host(&self.addr).await?.collect();
        let Some(addr) = addrs.first().copied() else {
            return Err(io::Error::new(
                io::ErrorKind::NotFound,
                format!("{} resolves to no address", self.addr),
            ));
        };
        let stream = tokio::time::timeout(self.timeout, tokio::net::TcpStream::connect(addr))
            .await
            .map_err(|_| {
                io::Error::new(
                    io::ErrorKind::TimedOut,
                    format!("connect to {addr} timed out after {:?}", self.timeout),
                )
            })??;
        // Small telegrams: send each at once rather than waiting for Nagle.
        stream.set_nodelay(true)?;
        Ok(Box::new(stream))
    }

    fn describe(&self) -> String {
        format!("tcp {}", self.addr)
    }
}

/// Connections handed over by someone else (the simulator plugs an in-memory pipe in; a test
/// plugs in a `tokio_test::io::Mock`). `connect` waits for the next one. When every sender is
/// gone, `connect` fails with `NotConnected`, as an unplugged device would.
#[derive(Debug)]
pub struct ChannelConnector {
    rx: Mutex<mpsc::Receiver<BoxDuplex>>,
    name: String,
}

impl ChannelConnector {
    /// A connector and the sender that plugs connections into it.
    pub fn new(name: impl Into<String>) -> (Self, mpsc::Sender<BoxDuplex>) {
        let (tx, rx) = mpsc::channel(4);
        (
            Self {
                rx: Mutex::new(rx),
                name: name.into(),
            },
            tx,
        )
    }
}

impl Connector for ChannelConnector {
    async fn connect(&self) -> io::Result<BoxDuplex> {
        self.rx.lock().await.recv().await.ok_or_else(|| {
            io::Error::new(
                io::ErrorKind::NotConnected,
                format!("{}: unplugged", self.name),
            )
        })
    }

    fn describe(&self) -> String {
        format!("channel {}", self.name)
    }
}

impl std::fmt::Debug for dyn Duplex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Duplex")
    }
}

/// Capped exponential backoff for reconnects.
#[derive(Debug, Clone)]
pub struct Backoff {
    initial: Duration,
    max: Duration,
    next: Duration,
}

impl Backoff {
    pub fn new(initial: Duration, max: Duration) -> Self {
        Self {
            initial,
            max,
            next: initial,
        }
    }
    /// The delay before the next attempt; doubles each call up to the cap.
    pub fn next_delay(&mut self) -> Duration {
        let d = self.next;
        self.next = (self.next * 2).min(self.max);
        d
    }
    /// Back to the initial delay after a successful connection.
    pub fn reset(&mut self) {
        self.next = self.initial;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    #[test]
    fn backoff_doubles_and_caps() {
        let mut b = Backoff::new(Duration::from_millis(100), Duration::from_millis(350));
        let d: Vec<_> = (0..4).map(|_| b.next_delay().as_millis()).collect();
        assert_eq!(d, vec![100, 200, 350, 350]);
        b.reset();
        assert_eq!(b.next_delay().as_millis(), 100);
    }

    #[tokio::test]
    async fn channel_connector_hands_over_and_reports_unplug() {
        let (conn, tx) = ChannelConnector::new("tim");
        let (a, mut b) = tokio::io::duplex(64);
        tx.send(Box::new(a)).await.map_err(|_| "send").unwrap();
        let mut s = conn.connect().await.unwrap();
        s.write_all(b"hi").await.unwrap();
        let mut buf = [0u8; 2];
        b.read_exact(&mut buf).await.unwrap();
        assert_eq!(&buf, b"hi");
        drop(tx);
        assert_eq!(
            conn.connect().await.err().map(|e| e.kind()),
            Some(io::ErrorKind::NotConnected)
        );
    }

    #[tokio::test]
    async fn tcp_connect_to_a_silent_port_gives_up_within_the_timeout() {
        // A listener that never accepts still completes the handshake (backlog), so use an
        // address that is refused instead: a freshly closed port.
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap();
        drop(l);
        let c = TcpConnector {
            addr: addr.to_string(),
            timeout: Duration::from_millis(500),
        };
        let t0 = std::time::Instant::now();
        assert!(c.connect().await.is_err());
        assert!(t0.elapsed() < Duration::from_secs(2));
    }
}
