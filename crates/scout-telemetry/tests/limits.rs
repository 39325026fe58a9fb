//! The dashboard server against hostile TCP clients: half-sent headers, slow bodies, floods
//! of connections from one client and from many, against a server bound to port 0.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

mod common;

use common::Stack;
use futures_util::StreamExt;
use scout_telemetry::TelemetryOptions;
use scout_types::health::TelemetryHealth;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpSocket, TcpStream};
use tokio_tungstenite::connect_async;

fn health(s: &Stack) -> TelemetryHealth {
    s.handle.app().commander().health().get()
}

/// A TCP connection to the dashboard from the loopback address `127.0.0.<from>`.
async fn connect_from(s: &Stack, from: u8) -> TcpStream {
    let socket = TcpSocket::new_v4().unwrap();
    socket
        .bind(SocketAddr::new(
            IpAddr::V4(Ipv4Addr::new(127, 0, 0, from)),
            0,
        ))
        .unwrap();
    socket.connect(s.handle.http_addr()).await.unwrap()
}

/// Whether the server closes `conn` within `within` (end of stream or reset), reading and
/// discarding whatever it sends first.
async fn closed_within(conn: &mut TcpStream, within: Duration) -> bool {
    let mut buf = [0u8; 4096];
    let end = tokio::time::Instant::now() + within;
    loop {
        match tokio::time::timeout_at(end, conn.read(&mut buf)).await {
            Err(_) => return false,
            Ok(Ok(0)) | Ok(Err(_)) => return true,
            Ok(Ok(_)) => {}
        }
    }
}

/// The status and body of one request on `conn` (`Connection: close`).
async fn request(conn: &mut TcpStream, method: &str, path: &str, body: &str) -> (u16, String) {
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\
         Content-Length: {}\r\n\r\n{body}",
        body.len()
    );
    conn.write_all(req.as_bytes()).await.unwrap();
    let mut resp = Vec::new();
    tokio::time::timeout(Duration::from_secs(5), conn.read_to_end(&mut resp))
        .await
        .expect("a response within 5 s")
        .unwrap();
    let text = String::from_utf8_lossy(&resp).into_owned();
    let status = text
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no status line in {text:?}"));
    let body = text.split("\r\n\r\n").nth(1).unwrap_or("").to_owned();
    (status, body)
}

/// Waits (up to 5 s) until the server's health satisfies `ok`.
async fn until(s: &Stack, what: &str, ok: impl Fn(&TelemetryHealth) -> bool) {
    for _ in 0..250 {
        if ok(&health(s)) {
            return;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    panic!("never {what}: {:?}", health(s));
}

/// Waits until the server's count of open connections is `n`.
async fn until_open(s: &Stack, n: u32) {
    until(s, &format!("{n} connections open"), |h| h.connections == n).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_half_sent_header_is_closed_after_the_header_timeout_and_counted() {
    let mut opts = TelemetryOptions::local();
    opts.header_timeout = Duration::from_millis(300);
    let s = Stack::start(opts);
    let mut half = TcpStream::connect(s.handle.http_addr()).await.unwrap();
    half.write_all(b"GET /api/state HTTP/1.1\r\nHost: 127.0")
        .await
        .unwrap();
    let mut silent = TcpStream::connect(s.handle.http_addr()).await.unwrap();
    let t0 = Instant::now();
    assert!(closed_within(&mut half, Duration::from_secs(3)).await);
    let took = t0.elapsed();
    assert!(took >= Duration::from_millis(250), "closed after {took:?}");
    assert!(closed_within(&mut silent, Duration::from_secs(3)).await);
    until_open(&s, 0).await;
    let h = health(&s);
    // Only the begun request counts; a connection that never sent anything (a browser's
    // spare one, a keep-alive gone idle) is closed without blame.
    assert_eq!(h.timed_out, 1, "{h:?}");
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idle_keep_alive_connection_is_closed_quietly_after_the_header_timeout() {
    let mut opts = TelemetryOptions::local();
    opts.header_timeout = Duration::from_millis(300);
    let s = Stack::start(opts);
    let mut conn = TcpStream::connect(s.handle.http_addr()).await.unwrap();
    conn.write_all(b"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        .await
        .unwrap();
    let mut first = [0u8; 12];
    conn.read_exact(&mut first).await.unwrap();
    assert_eq!(&first, b"HTTP/1.1 200");
    assert!(closed_within(&mut conn, Duration::from_secs(3)).await);
    assert_eq!(health(&s).timed_out, 0);
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_body_gets_408_after_the_request_timeout() {
    let mut opts = TelemetryOptions::local();
    opts.request_timeout = Duration::from_millis(300);
    let s = Stack::start(opts);
    let mut conn = TcpStream::connect(s.handle.http_addr()).await.unwrap();
    conn.write_all(
        b"POST /api/command HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 100\r\n\r\n{\"cmd\"",
    )
    .await
    .unwrap();
    let mut resp = vec![0u8; 512];
    let n = tokio::time::timeout(Duration::from_secs(3), conn.read(&mut resp))
        .await
        .expect("an answer within 3 s")
        .unwrap();
    let text = String::from_utf8_lossy(&resp[..n]);
    assert!(text.starts_with("HTTP/1.1 408"), "{text}");
    assert!(text.contains("telemetry.request_timeout_s"), "{text}");
    assert_eq!(health(&s).timed_out, 1);
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_header_larger_than_the_read_buffer_is_refused_with_431() {
    let s = Stack::start(TelemetryOptions::local());
    let mut conn = TcpStream::connect(s.handle.http_addr()).await.unwrap();
    let junk = "a".repeat(scout_telemetry::serve::MAX_READ_BUFFER * 2);
    let req = format!("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Junk: {junk}\r\n\r\n");
    // The server may close before it has read everything; the answer is what counts.
    let _ = conn.write_all(req.as_bytes()).await;
    let mut resp = vec![0u8; 256];
    let n = tokio::time::timeout(Duration::from_secs(3), conn.read(&mut resp))
        .await
        .expect("an answer within 3 s")
        .unwrap();
    let text = String::from_utf8_lossy(&resp[..n]);
    assert!(text.starts_with("HTTP/1.1 431"), "{text}");
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_cap_refuses_connection_n_plus_1_when_all_are_busy_and_admits_again_after_one_closes() {
    let mut opts = TelemetryOptions::local();
    opts.max_connections = 3;
    opts.max_connections_per_ip = 10;
    let s = Stack::start(opts);
    // WebSockets are busy for good: they are never displaced.
    let mut sockets = Vec::new();
    for _ in 0..3 {
        sockets.push(connect_async(s.ws_url("")).await.unwrap().0);
    }
    until_open(&s, 3).await;
    let mut fourth = TcpStream::connect(s.handle.http_addr()).await.unwrap();
    assert!(closed_within(&mut fourth, Duration::from_secs(2)).await);
    let h = health(&s);
    assert_eq!(
        h.connections_refused.counts.get("max_connections"),
        Some(&1)
    );
    assert!(
        h.connections_refused
            .last_message
            .as_deref()
            .is_some_and(|m| m.contains("telemetry.max_connections")),
        "{h:?}"
    );
    assert_eq!(h.displaced, 0);
    let mut ws = sockets.pop().unwrap();
    ws.close(None).await.unwrap();
    while let Some(Ok(_)) = ws.next().await {}
    until_open(&s, 2).await;
    let mut again = TcpStream::connect(s.handle.http_addr()).await.unwrap();
    let (status, body) = request(&mut again, "GET", "/api/state", "").await;
    assert_eq!(status, 200, "{body}");
    assert!(body.contains("\"type\":\"state\""), "{body}");
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn when_full_a_new_connection_displaces_the_one_idle_longest() {
    let mut opts = TelemetryOptions::local();
    opts.max_connections = 3;
    opts.max_connections_per_ip = 10;
    let s = Stack::start(opts);
    let mut idle = Vec::new();
    for i in 0..3 {
        idle.push(TcpStream::connect(s.handle.http_addr()).await.unwrap());
        until_open(&s, i + 1).await;
    }
    let mut mine = TcpStream::connect(s.handle.http_addr()).await.unwrap();
    let (status, body) = request(&mut mine, "POST", "/api/command", r#"{"cmd":"estop"}"#).await;
    assert_eq!(status, 200, "{body}");
    assert!(s.bus.estop.borrow().engaged);
    // The oldest went, the other two are still open.
    assert!(closed_within(&mut idle[0], Duration::from_secs(2)).await);
    assert!(!closed_within(&mut idle[1], Duration::from_millis(200)).await);
    let h = health(&s);
    assert_eq!(h.displaced, 1, "{h:?}");
    assert!(h.connections_refused.counts.is_empty(), "{h:?}");
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_client_gets_its_share_and_others_still_get_in() {
    let mut opts = TelemetryOptions::local();
    opts.max_connections = 10;
    opts.max_connections_per_ip = 2;
    let s = Stack::start(opts);
    let _a = connect_from(&s, 2).await;
    let _b = connect_from(&s, 2).await;
    until_open(&s, 2).await;
    let mut third = connect_from(&s, 2).await;
    assert!(closed_within(&mut third, Duration::from_secs(2)).await);
    let refused = health(&s).connections_refused;
    assert_eq!(refused.counts.get("max_connections_per_ip"), Some(&1));
    assert!(
        refused
            .last_message
            .as_deref()
            .is_some_and(|m| m.contains("127.0.0.2 has 2")),
        "{refused:?}"
    );
    let mut other = connect_from(&s, 1).await;
    let (status, body) = request(
        &mut other,
        "POST",
        "/api/command",
        r#"{"cmd":"estop","id":1}"#,
    )
    .await;
    assert_eq!(status, 200, "{body}");
    assert!(body.contains("\"ack\""), "{body}");
    assert!(s.bus.estop.borrow().engaged);
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_from_one_client_leaves_the_server_serving() {
    let mut opts = TelemetryOptions::local();
    opts.header_timeout = Duration::from_millis(500);
    let s = Stack::start(opts.clone());
    let mut flood = Vec::new();
    for _ in 0..300 {
        let mut c = connect_from(&s, 3).await;
        let _ = c.write_all(b"GET / HTTP/1.1\r\nHo").await;
        flood.push(c);
    }
    let share = opts.max_connections_per_ip;
    until(&s, "all but its share refused", |h| {
        h.connections_refused.counts.get("max_connections_per_ip")
            == Some(&(300 - u64::from(share)))
    })
    .await;
    assert_eq!(health(&s).connections, share);
    let mut me = connect_from(&s, 1).await;
    let (status, body) = request(&mut me, "POST", "/api/command", r#"{"cmd":"estop"}"#).await;
    assert_eq!(status, 200, "{body}");
    assert!(s.bus.estop.borrow().engaged);
    until_open(&s, 0).await;
    assert_eq!(health(&s).timed_out, u64::from(share));
    s.stop().await;
}
