//! One open connection: the byte stream split in halves, the session core, and the handshake.
//! Shared by the actor and [`probe`](crate::probe).

use crate::ArmError;
use crate::session::{BoardIdentity, HostSession, LinkEvent};
use crate::timing::HANDSHAKE_HEARTBEAT;
use scout_link::{HostToBoard, MAX_FRAME_LEN, PROTOCOL_VERSION, encode};
use scout_types::health::LinkHealth;
use scout_types::io::BoxDuplex;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt, ReadHalf, WriteHalf};
use tokio::time::Instant;

pub(crate) struct Link {
    rd: ReadHalf<BoxDuplex>,
    wr: WriteHalf<BoxDuplex>,
    pub(crate) session: HostSession,
    rx: Box<[u8; 1024]>,
    tx: [u8; MAX_FRAME_LEN],
    write_timeout: Duration,
    pub(crate) target: String,
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Link")
            .field("target", &self.target)
            .finish_non_exhaustive()
    }
}

impl Link {
    pub(crate) fn new(
        stream: BoxDuplex,
        target: String,
        ttl_ms: u16,
        write_timeout: Duration,
    ) -> Self {
        let (rd, wr) = tokio::io::split(stream);
        Self {
            rd,
            wr,
            session: HostSession::new(ttl_ms),
            rx: Box::new([0; 1024]),
            tx: [0; MAX_FRAME_LEN],
            write_timeout,
            target,
        }
    }

    /// Writes one frame (whole, flushed) or fails within the write timeout.
    pub(crate) async fn send(&mut self, msg: &HostToBoard) -> Result<(), ArmError> {
        let frame = encode(msg, &mut self.tx)?;
        let write = async {
            self.wr.write_all(frame).await?;
            self.wr.flush().await
        };
        match tokio::time::timeout(self.write_timeout, write).await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(error)) => Err(ArmError::Io { op: "write", error }),
            Err(_) => Err(ArmError::WriteTimeout {
                after: self.write_timeout,
            }),
        }
    }

    /// Writes a bare delimiter: ends whatever partial frame the board holds from before.
    pub(crate) async fn resync(&mut self) -> Result<(), ArmError> {
        let write = async {
            self.wr.write_all(&[scout_link::DELIMITER]).await?;
            self.wr.flush().await
        };
        match tokio::time::timeout(self.write_timeout, write).await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(error)) => Err(ArmError::Io { op: "write", error }),
            Err(_) => Err(ArmError::WriteTimeout {
                after: self.write_timeout,
            }),
        }
    }

    /// Reads what is available (waiting for at least one byte) and decodes it into `events`.
    /// Cancel-safe: nothing is awaited after the read completes.
    pub(crate) async fn receive(
        &mut self,
        health: &mut LinkHealth,
        events: &mut Vec<LinkEvent>,
    ) -> Result<(), ArmError> {
        let n = self
            .rd
            .read(&mut self.rx[..])
            .await
            .map_err(|error| ArmError::Io { op: "read", error })?;
        if n == 0 {
            return Err(ArmError::Closed);
        }
        let now = Instant::now();
        self.session.receive(&self.rx[..n], now, health, events);
        Ok(())
    }

    /// Closes the write side (TCP FIN), best effort.
    pub(crate) async fn close(&mut self) {
        let _ = tokio::time::timeout(self.write_timeout, self.wr.shutdown()).await;
    }

    /// Heartbeats until the board says hello or `timeout` passes. Returns the board and any
    /// events that arrived after its hello in the same read.
    pub(crate) async fn handshake(
        &mut self,
        timeout: Duration,
        health: &mut LinkHealth,
    ) -> Result<(BoardIdentity, Vec<LinkEvent>), ArmError> {
        let deadline = Instant::now() + timeout;
        self.resync().await?;
        let mut beat = tokio::time::interval(HANDSHAKE_HEARTBEAT);
        let mut events = Vec::new();
        loop {
            tokio::select! {
                biased;
                _ = tokio::time::sleep_until(deadline) => {
                    return Err(ArmError::HandshakeTimeout { target: self.target.clone(), after: timeout });
                }
                _ = beat.tick() => {
                    let hb = self.session.heartbeat();
                    self.send(&hb).await?;
                }
                r = self.receive(health, &mut events) => {
                    r?;
                    if let Some(w) = self.session.bad_frame_warning(Instant::now()) {
                        tracing::warn!(link = %self.target, "arm link: {w}");
                    }
                    // Sensor frames before the hello are from a board we have not vetted yet.
                    while !events.is_empty() {
                        match events.remove(0) {
                            LinkEvent::Hello(id) => return Ok((id, events)),
                            LinkEvent::Incompatible(board) => {
                                return Err(ArmError::Refused { board, host: PROTOCOL_VERSION });
                            }
                            _ => {}
                        }
                    }
                }
            }
        }
    }
}
