//! The gpsd source (`gps.source = "gpsd"`): a thin task around [`GpsdClient`]. It connects to
//! gpsd over TCP (with a connect timeout), asks for raw NMEA, passes gpsd's NMEA bytes to the
//! GPS actor as [`NmeaChunk`]s, and publishes its connection health. When gpsd is not there or
//! goes away, the task reconnects with the same capped backoff as the serial source, and the
//! actor sees a receiver that fell silent: the fix ages out and the goal state turns to
//! `NoFix`, as with any GPS outage.

use crate::GpsError;
use crate::actor::{SourceHealthTx, source_backoff};
use crate::gpsd::{GpsdClient, GpsdEvent, Reply, WATCH_NMEA};
use scout_types::health::{GpsSourceHealth, LinkState};
use scout_types::io::{BoxDuplex, Connector, TcpConnector};
use scout_types::{NmeaChunk, Stamp};
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::{mpsc, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// How long a TCP connect to gpsd may take. gpsd runs on the robot or next to it: a connect
/// that takes longer is to a host that is gone, and the backoff tries again.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);
/// How long sending the watch request may take (a few dozen bytes to a server that stopped
/// reading means it is stuck).
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(2);

/// Reads gpsd at `addr` (host:port) and passes its NMEA to `nmea_tx` until `token` is
/// cancelled. Returns the connection's health, for [`crate::GpsChannels::source`].
pub fn gpsd_source(
    tracker: &TaskTracker,
    token: CancellationToken,
    addr: String,
    nmea_tx: mpsc::Sender<NmeaChunk>,
) -> watch::Receiver<GpsSourceHealth> {
    let (health, rx) = SourceHealthTx::new(format!("gpsd {addr}"));
    tracker.spawn(run(addr, token, nmea_tx, health));
    rx
}

/// Why a connection ended.
enum End {
    /// Cancelled, or nobody takes the NMEA any more.
    Stopped,
    /// Lost: `watched` says whether gpsd had acknowledged the watch (the backoff starts
    /// over after a connection that worked).
    Lost { error: GpsError, watched: bool },
}

async fn run(
    addr: String,
    token: CancellationToken,
    nmea_tx: mpsc::Sender<NmeaChunk>,
    mut health: SourceHealthTx,
) {
    let connector = TcpConnector {
        addr: addr.clone(),
        timeout: CONNECT_TIMEOUT,
    };
    let mut backoff = source_backoff();
    let mut connected_before = false;
    loop {
        health.set_state(LinkState::Connecting);
        let connected = tokio::select! {
            biased;
            () = token.cancelled() => break,
            r = connector.connect() => r,
        };
        match connected {
            Err(source) => {
                let addr = addr.clone();
                health.record(&GpsError::Gpsd { addr, source });
            }
            Ok(stream) => {
                if connected_before {
                    health.health.reconnects += 1;
                }
                connected_before = true;
                health.set_state(LinkState::Connected);
                match connection(stream, &addr, &token, &nmea_tx, &mut health).await {
                    End::Stopped => break,
                    End::Lost { error, watched } => {
                        if watched {
                            backoff.reset();
                        }
                        health.record(&error);
                    }
                }
            }
        }
        health.set_state(LinkState::Backoff);
        tokio::select! {
            biased;
            () = token.cancelled() => break,
            () = tokio::time::sleep(backoff.next_delay()) => {}
        }
    }
    health.set_state(LinkState::Closed);
    tracing::debug!(addr, "gpsd source stopped");
}

/// Runs one connection: the watch request, then gpsd's output until it ends.
async fn connection(
    mut stream: BoxDuplex,
    addr: &str,
    token: &CancellationToken,
    nmea_tx: &mpsc::Sender<NmeaChunk>,
    health: &mut SourceHealthTx,
) -> End {
    let lost = |source: std::io::Error, watched| End::Lost {
        error: GpsError::Gpsd {
            addr: addr.to_owned(),
            source,
        },
        watched,
    };
    let write = async {
        stream.write_all(WATCH_NMEA).await?;
        stream.flush().await
    };
    match tokio::time::timeout(WRITE_TIMEOUT, write).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return lost(e, false),
        Err(_) => {
            let e = std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                format!("sending the watch request took over {WRITE_TIMEOUT:?}"),
            );
            return lost(e, false);
        }
    }
    let mut client = GpsdClient::new();
    let mut buf = vec![0u8; 4096];
    loop {
        let n = tokio::select! {
            biased;
            () = token.cancelled() => return End::Stopped,
            r = stream.read(&mut buf) => match r {
                Ok(n) => n,
                Err(e) => return lost(e, client.watching()),
            },
        };
        if n == 0 {
            let e = std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "gpsd closed the connection",
            );
            return lost(e, client.watching());
        }
        let stamp = Stamp::now();
        let mut bytes = Vec::new();
        let mut errors = Vec::new();
        let mut replies = 0;
        client.feed(buf.get(..n).unwrap_or_default(), |e| match e {
            GpsdEvent::Nmea(b) => bytes.extend_from_slice(b),
            GpsdEvent::Reply(r) => {
                replies += 1;
                match r {
                    Reply::Watching => tracing::info!(addr, "gpsd: watching NMEA"),
                    Reply::Device { path, active } => {
                        tracing::info!(addr, path, active, "gpsd: receiver opened or closed");
                    }
                    Reply::Other { class } => tracing::debug!(addr, class, "gpsd: skipped"),
                    Reply::Version { .. } | Reply::Devices { .. } => {}
                }
            }
            GpsdEvent::Error(e) => errors.push(e),
        });
        if replies > 0 {
            health.health.replies += replies;
            health.health.device = client.describe();
            if let Some(device) = &health.health.device {
                tracing::info!(addr, "{device}");
            }
            health.publish();
        }
        for e in &errors {
            health.record(e);
        }
        if bytes.is_empty() {
            continue;
        }
        // Waits when the queue is full, as the serial source does: gpsd buffers meanwhile,
        // and drops a client that falls far behind (which then reconnects).
        let chunk = NmeaChunk { stamp, bytes };
        tokio::select! {
            biased;
            () = token.cancelled() => return End::Stopped,
            r = nmea_tx.send(chunk) => if r.is_err() { return End::Stopped },
        }
    }
}
