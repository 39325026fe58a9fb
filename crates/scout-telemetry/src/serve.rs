//! The dashboard's HTTP server: an accept loop that admits each connection by
//! [`Admission`], and hyper's HTTP/1 with a header timeout and a bounded read buffer.
//!
//! A connection keeps its place in the book until its socket closes, also after it became a
//! WebSocket (the place rides inside the socket that hyper hands to the upgrade), so the cap
//! covers everything a client can hold open. A refused connection is accepted and closed at
//! once: left in the kernel's queue it would hold a socket anyway, and could not be counted.
//! A displaced one (see [`crate::admit`]) is closed by its task, told through a token.

use crate::admit::{Admission, ConnId, Refusal};
use crate::command::HealthBook;
use crate::throttle::{LogThrottle, held_note};
use axum::Router;
use axum::http::StatusCode;
use hyper::server::conn::http1;
use hyper_util::rt::{TokioIo, TokioTimer};
use std::collections::HashMap;
use std::convert::Infallible;
use std::io;
use std::net::{IpAddr, SocketAddr};
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tower::ServiceExt;

/// The limits of the accept loop and of each HTTP connection.
#[derive(Debug, Clone)]
pub struct ServeLimits {
    /// Open connections at most, HTTP and WebSocket together.
    pub max_connections: u32,
    /// Open connections at most from one client (see [`crate::admit`]).
    pub max_connections_per_ip: u32,
    /// Time to send a request's header. hyper runs this timer also while a keep-alive
    /// connection waits for its next request, so it is the idle timeout as well.
    pub header_timeout: Duration,
}

/// Largest read buffer of one connection: a request header that does not fit is answered 431.
/// hyper's default (about 400 KiB) would let each connection hold that much.
pub const MAX_READ_BUFFER: usize = 16 * 1024;

/// How long shutdown lets requests in flight finish.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(1);

/// After a failed accept (out of file descriptors), wait this long before the next: retrying
/// at once would spin.
const ACCEPT_RETRY: Duration = Duration::from_millis(50);

/// One warning per this period for each kind of trouble; the counts stay exact.
const LOG_PERIOD: Duration = Duration::from_secs(10);

#[derive(Debug)]
struct Gate {
    book: Mutex<Book>,
    health: Arc<HealthBook>,
    refused_log: Mutex<LogThrottle>,
    trouble_log: Mutex<LogThrottle>,
}

#[derive(Debug)]
struct Book {
    admission: Admission,
    /// Cancelled to close a connection that was displaced.
    closers: HashMap<ConnId, CancellationToken>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Gate {
    fn admit(self: &Arc<Self>, peer: IpAddr) -> Result<(Place, CancellationToken), Refusal> {
        let close = CancellationToken::new();
        let (admitted, open) = {
            let mut book = lock(&self.book);
            let admitted = book.admission.admit(peer)?;
            if let Some(closer) = admitted.displaced.and_then(|d| book.closers.remove(&d)) {
                closer.cancel();
            }
            book.closers.insert(admitted.id, close.clone());
            (admitted, book.admission.open())
        };
        let displaced = u64::from(admitted.displaced.is_some());
        self.health.update(|h| {
            h.connections = open;
            h.displaced += displaced;
        });
        if displaced > 0
            && let Some(held) = lock(&self.refused_log).allow(Instant::now())
        {
            tracing::warn!(
                "dashboard: full (telemetry.max_connections); closed the connection idle \
                 longest to admit one from {peer}{}",
                held_note(held)
            );
        }
        let place = Place {
            gate: self.clone(),
            id: admitted.id,
        };
        Ok((place, close))
    }

    fn busy(&self, id: ConnId) {
        lock(&self.book).admission.busy(id);
    }

    fn idle(&self, id: ConnId) {
        lock(&self.book).admission.idle(id);
    }

    fn refused(&self, peer: SocketAddr, why: &Refusal) {
        let message = format!("closed a connection from {peer}: {why}");
        self.health
            .update(|h| h.connections_refused.record(why.kind(), message.as_str()));
        if let Some(held) = lock(&self.refused_log).allow(Instant::now()) {
            tracing::warn!("dashboard: {message}{}", held_note(held));
        }
    }

    /// Counts and logs (thinned) a connection that ended on a timeout.
    fn timed_out(&self, what: &str) {
        self.health.update(|h| h.timed_out += 1);
        if let Some(held) = lock(&self.trouble_log).allow(Instant::now()) {
            tracing::warn!("dashboard: {what}{}", held_note(held));
        }
    }
}

/// A connection's place in the book, given back when it is dropped.
#[derive(Debug)]
struct Place {
    gate: Arc<Gate>,
    id: ConnId,
}

impl Drop for Place {
    fn drop(&mut self) {
        let open = {
            let mut book = lock(&self.gate.book);
            book.admission.release(self.id);
            book.closers.remove(&self.id);
            book.admission.open()
        };
        self.gate.health.update(|h| h.connections = open);
    }
}

/// A TCP stream that holds its [`Place`] for as long as it lives.
#[derive(Debug)]
struct Admitted {
    stream: TcpStream,
    _place: Place,
    /// Whether the client sent bytes after our last write: a header timeout then means a
    /// request begun and not finished (counted), not a keep-alive connection gone idle or a
    /// browser's spare connection that never sent anything (closed quietly).
    unanswered: Arc<AtomicBool>,
}

impl AsyncRead for Admitted {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let before = buf.filled().len();
        let r = Pin::new(&mut this.stream).poll_read(cx, buf);
        if buf.filled().len() > before {
            this.unanswered.store(true, Ordering::Relaxed);
        }
        r
    }
}

impl AsyncWrite for Admitted {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        this.unanswered.store(false, Ordering::Relaxed);
        Pin::new(&mut this.stream).poll_write(cx, buf)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        this.unanswered.store(false, Ordering::Relaxed);
        Pin::new(&mut this.stream).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_shutdown(cx)
    }
}

/// Serves `router` on `listener` until `shutdown`; connections run on `tracker`.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    limits: ServeLimits,
    health: Arc<HealthBook>,
    shutdown: CancellationToken,
    tracker: TaskTracker,
) {
    let gate = Arc::new(Gate {
        book: Mutex::new(Book {
            admission: Admission::new(limits.max_connections, limits.max_connections_per_ip),
            closers: HashMap::new(),
        }),
        health,
        refused_log: Mutex::new(LogThrottle::new(LOG_PERIOD)),
        trouble_log: Mutex::new(LogThrottle::new(LOG_PERIOD)),
    });
    let mut http = http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout)
        .max_buf_size(MAX_READ_BUFFER);
    loop {
        let accepted = tokio::select! {
            _ = shutdown.cancelled() => break,
            a = listener.accept() => a,
        };
        let (stream, peer) = match accepted {
            Ok(a) => a,
            Err(e) => {
                if let Some(held) = lock(&gate.trouble_log).allow(Instant::now()) {
                    tracing::warn!("dashboard: accept failed: {e}{}", held_note(held));
                }
                tokio::time::sleep(ACCEPT_RETRY).await;
                continue;
            }
        };
        let (place, close) = match gate.admit(peer.ip()) {
            Ok(p) => p,
            Err(why) => {
                gate.refused(peer, &why);
                drop(stream);
                continue;
            }
        };
        // Replies are small and written at once; Nagle's delay would only add latency.
        let _ = stream.set_nodelay(true);
        let id = place.id;
        let unanswered = Arc::new(AtomicBool::new(false));
        let io = TokioIo::new(Admitted {
            stream,
            _place: place,
            unanswered: unanswered.clone(),
        });
        let (svc_gate, svc_router) = (gate.clone(), router.clone());
        let service = hyper::service::service_fn(move |req| {
            svc_gate.busy(id);
            let gate = svc_gate.clone();
            let router = svc_router.clone();
            async move {
                let resp = router.oneshot(req.map(axum::body::Body::new)).await?;
                // A WebSocket stays busy: it is never displaced.
                if resp.status() != StatusCode::SWITCHING_PROTOCOLS {
                    gate.idle(id);
                }
                Ok::<_, Infallible>(resp)
            }
        });
        let conn = http.serve_connection(io, service).with_upgrades();
        let gate = gate.clone();
        let shutdown = shutdown.clone();
        let header_timeout = limits.header_timeout;
        tracker.spawn(async move {
            tokio::pin!(conn);
            let result = tokio::select! {
                r = conn.as_mut() => r,
                // Displaced by a newer connection: close at once.
                _ = close.cancelled() => return,
                _ = shutdown.cancelled() => {
                    conn.as_mut().graceful_shutdown();
                    tokio::time::timeout(SHUTDOWN_GRACE, conn.as_mut())
                        .await
                        .unwrap_or(Ok(()))
                }
            };
            match result {
                Ok(()) => {}
                Err(e) if e.is_timeout() && unanswered.load(Ordering::Relaxed) => {
                    gate.timed_out(&format!(
                        "closed a connection from {peer}: its request header did not arrive \
                         whole within {} s (telemetry.header_timeout_s)",
                        header_timeout.as_secs_f64()
                    ));
                }
                Err(e) if e.is_timeout() => {
                    tracing::debug!("dashboard connection from {peer} closed idle");
                }
                Err(e) => tracing::debug!("dashboard connection from {peer}: {e}"),
            }
        });
    }
}
