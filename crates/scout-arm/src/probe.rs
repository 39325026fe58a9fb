//! `scout arm probe`: handshake with a board, then watch what it sends. Never drives.

use crate::ArmError;
use crate::link::Link;
use crate::session::{BoardIdentity, LinkEvent};
use crate::timing::HEARTBEAT;
use scout_link::DEFAULT_DRIVE_TTL_MS;
use scout_types::health::LinkHealth;
use scout_types::io::Connector;
use std::collections::VecDeque;
use std::time::Duration;
use tokio::time::Instant;

/// An open, vetted connection to a board (see [`probe`]).
#[derive(Debug)]
pub struct Probe {
    /// Who answered the handshake.
    pub board: BoardIdentity,
    /// Frames good/bad and errors so far.
    pub health: LinkHealth,
    link: Link,
    pending: VecDeque<LinkEvent>,
    timeout: Duration,
    next_heartbeat: Instant,
}

/// Connects through `connector` and handshakes, both within `timeout`. Refuses a board of
/// another protocol version ([`ArmError::Refused`]). Sends only heartbeats (and the bare
/// delimiter that resynchronises the board's receiver): the motors stay as they are.
pub async fn probe(connector: &impl Connector, timeout: Duration) -> Result<Probe, ArmError> {
    let target = connector.describe();
    let stream = match tokio::time::timeout(timeout, connector.connect()).await {
        Err(_) => {
            return Err(ArmError::ConnectTimeout {
                target,
                after: timeout,
            });
        }
        Ok(Err(error)) => return Err(ArmError::Connect { target, error }),
        Ok(Ok(s)) => s,
    };
    let mut link = Link::new(stream, target, DEFAULT_DRIVE_TTL_MS, timeout);
    let mut health = LinkHealth::default();
    let (board, early) = link.handshake(timeout, &mut health).await?;
    Ok(Probe {
        board,
        health,
        link,
        pending: early.into(),
        timeout,
        next_heartbeat: Instant::now() + HEARTBEAT,
    })
}

impl Probe {
    /// The next thing the board sends (sensor frame, NMEA bytes, fault, hello). Bad frames
    /// are counted in [`Probe::health`] and skipped. Fails when the board closes the link,
    /// is silent for the probe's timeout, or now says hello with another protocol.
    pub async fn next_event(&mut self) -> Result<LinkEvent, ArmError> {
        loop {
            if let Some(ev) = self.pending.pop_front() {
                if let LinkEvent::Incompatible(board) = ev {
                    return Err(ArmError::Refused {
                        board,
                        host: scout_link::PROTOCOL_VERSION,
                    });
                }
                return Ok(ev);
            }
            let silent_since = self.health.last_frame.unwrap_or_else(Instant::now);
            let mut events = Vec::new();
            tokio::select! {
                biased;
                _ = tokio::time::sleep_until(self.next_heartbeat) => {
                    self.next_heartbeat += HEARTBEAT;
                    let hb = self.link.session.heartbeat();
                    self.link.send(&hb).await?;
                }
                _ = tokio::time::sleep_until(silent_since + self.timeout) => {
                    return Err(ArmError::Silent { after: self.timeout });
                }
                r = self.link.receive(&mut self.health, &mut events) => {
                    r?;
                    self.pending.extend(events);
                }
            }
        }
    }

    /// Closes the connection.
    pub async fn close(mut self) {
        self.link.close().await;
    }
}
