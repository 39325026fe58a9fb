//! A TCP front for the Foxglove server. The `foxglove` crate accepts every connection and
//! waits for its WebSocket handshake without a timeout, and offers no hook to refuse one. So
//! Scout listens on `telemetry.foxglove_bind` itself, lets in at most
//! `telemetry.foxglove_max_clients` connections (a semaphore taken on accept), and forwards
//! each one's bytes both ways to the Foxglove server on a private loopback port. A
//! connection the server has not answered within the header timeout (a handshake begun and
//! not finished, or never begun) is closed: the server answers a whole handshake at once.

use crate::command::HealthBook;
use crate::throttle::{LogThrottle, held_note};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// The counter kind of a refused Foxglove connection in `connections_refused`.
pub const REFUSED_KIND: &str = "foxglove_max_clients";

/// The limits of the front.
#[derive(Debug, Clone)]
pub struct FrontLimits {
    /// Foxglove connections at once.
    pub max_clients: usize,
    /// Time the Foxglove server has to answer a new connection.
    pub handshake_timeout: Duration,
}

/// After a failed accept (out of file descriptors), wait this long before the next.
const ACCEPT_RETRY: Duration = Duration::from_millis(50);

/// Forwards connections from `listener` to the Foxglove server at `backend` until `shutdown`.
pub async fn run(
    listener: TcpListener,
    backend: SocketAddr,
    limits: FrontLimits,
    health: Arc<HealthBook>,
    shutdown: CancellationToken,
    tracker: TaskTracker,
) {
    let places = Arc::new(Semaphore::new(limits.max_clients.max(1)));
    let log = Arc::new(Mutex::new(LogThrottle::new(Duration::from_secs(10))));
    let warn = move |message: &str| {
        let held = log
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .allow(Instant::now());
        if let Some(held) = held {
            tracing::warn!("foxglove: {message}{}", held_note(held));
        }
    };
    loop {
        let accepted = tokio::select! {
            _ = shutdown.cancelled() => break,
            a = listener.accept() => a,
        };
        let (client, peer) = match accepted {
            Ok(a) => a,
            Err(e) => {
                warn(&format!("accept failed: {e}"));
                tokio::time::sleep(ACCEPT_RETRY).await;
                continue;
            }
        };
        let Ok(place) = places.clone().try_acquire_owned() else {
            let message = format!(
                "closed a connection from {peer}: {} Foxglove clients are connected, the most \
                 allowed (telemetry.foxglove_max_clients)",
                limits.max_clients
            );
            health.update(|h| h.connections_refused.record(REFUSED_KIND, message.as_str()));
            warn(&message);
            continue;
        };
        let health = health.clone();
        let warn = warn.clone();
        let shutdown = shutdown.clone();
        let timeout = limits.handshake_timeout;
        tracker.spawn(async move {
            let _place = place;
            let forward = forward(client, backend, timeout);
            let result = tokio::select! {
                r = forward => r,
                _ = shutdown.cancelled() => Ok(()),
            };
            match result {
                Ok(()) => {}
                Err(Ended::Unanswered) => {
                    health.update(|h| h.timed_out += 1);
                    warn(&format!(
                        "closed a connection from {peer}: no WebSocket handshake within {} s \
                         (telemetry.header_timeout_s)",
                        timeout.as_secs_f64()
                    ));
                }
                Err(Ended::Backend(e)) => {
                    tracing::warn!("foxglove: cannot reach the server at {backend}: {e}");
                }
            }
        });
    }
}

#[derive(Debug)]
enum Ended {
    /// The server did not answer within the handshake timeout.
    Unanswered,
    Backend(std::io::Error),
}

/// Copies bytes both ways until either side closes.
async fn forward(
    mut client: TcpStream,
    backend: SocketAddr,
    handshake_timeout: Duration,
) -> Result<(), Ended> {
    let mut server = TcpStream::connect(backend).await.map_err(Ended::Backend)?;
    let _ = client.set_nodelay(true);
    let _ = server.set_nodelay(true);
    let (mut client_rx, mut client_tx) = client.split();
    let (mut server_rx, mut server_tx) = server.split();
    let upstream = tokio::io::copy(&mut client_rx, &mut server_tx);
    let downstream = async {
        let mut first = vec![0u8; 1024];
        let n = tokio::time::timeout(handshake_timeout, server_rx.read(&mut first))
            .await
            .map_err(|_| Ended::Unanswered)?
            .unwrap_or(0);
        if n == 0 {
            return Ok(());
        }
        if client_tx.write_all(&first[..n]).await.is_err() {
            return Ok(());
        }
        drop(first);
        let _ = tokio::io::copy(&mut server_rx, &mut client_tx).await;
        Ok(())
    };
    tokio::select! {
        _ = upstream => Ok(()),
        r = downstream => r,
    }
}
