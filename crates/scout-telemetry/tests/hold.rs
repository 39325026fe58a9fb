//! The hold test of the CI stage `hold` (`tests/hold/run.sh`): a running `scout sim` with its
//! dashboard, 500 half-open HTTP connections held against it from 20 loopback addresses, an
//! e-stop through the dashboard API while they are held, and the process's RSS after they
//! are gone. The server keeps at most `telemetry.max_connections` of them, each new one
//! displacing the one idle longest, so the e-stop's connection gets in too. Ignored by `cargo test`: it needs the `scout` binary (`SCOUT_BIN`, default
//! `target/debug/scout`) and takes some 20 s.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

use serde_json::Value;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpSocket, TcpStream};

/// Half-open connections held at once.
const HELD: usize = 500;
/// Loopback addresses they come from (127.0.0.10 …), so that each stays within one client's
/// share (`telemetry.max_connections_per_ip`).
const SOURCES: usize = 20;
/// RSS after the connections are gone may exceed the baseline by this fraction …
const RSS_GROWTH: f64 = 0.25;
/// … or by this many kB, whichever is larger.
const RSS_SLACK_KB: u64 = 8 * 1024;
/// Floods, one after the other: the memory the first one leaves with the allocator must be
/// reused by the next ones, not added to.
const ROUNDS: usize = 3;
/// How much RSS may still grow from the end of round 1 to the end of the last, kB.
const ROUND_SLACK_KB: u64 = 2 * 1024;

struct Server {
    child: Child,
    addr: SocketAddr,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The workspace root, against which relative paths of the environment are read (cargo runs
/// the test in the crate's folder).
fn root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

fn target_dir() -> PathBuf {
    root().join(std::env::var_os("CARGO_TARGET_DIR").unwrap_or("target".into()))
}

fn start_scout() -> Server {
    let bin = std::env::var_os("SCOUT_BIN")
        .map(|b| root().join(b))
        .unwrap_or_else(|| target_dir().join("debug/scout"));
    assert!(
        bin.exists(),
        "{} not found: build it (cargo build -p scout) or set SCOUT_BIN",
        bin.display()
    );
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let out = target_dir().join("hold");
    std::fs::create_dir_all(&out).unwrap();
    let log = std::fs::File::create(out.join("server.log")).unwrap();
    let child = Command::new(&bin)
        .current_dir(root())
        .args(["sim", "--http", &format!("127.0.0.1:{port}")])
        .args([
            "--set",
            &format!("record.dir={}", out.join("recordings").display()),
        ])
        .args(["--set", "telemetry.foxglove_bind=127.0.0.1:0"])
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(log.try_clone().unwrap())
        .stderr(log)
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", bin.display()));
    Server {
        child,
        addr: SocketAddr::from(([127, 0, 0, 1], port)),
    }
}

fn rss_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS in /proc/PID/status")
}

/// One request from 127.0.0.1 with `Connection: close`: status and JSON body.
async fn call(addr: SocketAddr, method: &str, path: &str, body: &str) -> (u16, Value) {
    let mut conn = TcpStream::connect(addr).await.unwrap();
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\
         Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    conn.write_all(req.as_bytes()).await.unwrap();
    let mut resp = Vec::new();
    tokio::time::timeout(Duration::from_secs(5), conn.read_to_end(&mut resp))
        .await
        .unwrap_or_else(|_| panic!("{method} {path}: no answer within 5 s"))
        .unwrap();
    let text = String::from_utf8_lossy(&resp);
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    (status, serde_json::from_str(body).unwrap_or(Value::Null))
}

async fn state(addr: SocketAddr) -> Value {
    let (status, v) = call(addr, "GET", "/api/state", "").await;
    assert_eq!(status, 200, "GET /api/state: {v}");
    v
}

async fn open_connections(addr: SocketAddr) -> u64 {
    telemetry_health(addr).await["connections"]
        .as_u64()
        .unwrap()
}

async fn telemetry_health(addr: SocketAddr) -> Value {
    state(addr).await["health"]["telemetry"].clone()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs the scout binary; run by .ci/run hold"]
async fn hold_500_half_open_connections() {
    let server = start_scout();
    let addr = server.addr;
    let pid = server.child.id();
    let t0 = Instant::now();
    loop {
        if TcpStream::connect(addr).await.is_ok() {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "scout sim did not listen on {addr} within 60 s"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    // Settle: the simulation and the dashboard warm up their buffers.
    for _ in 0..10 {
        state(addr).await;
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let seq_before = state(addr).await["seq"].as_u64().unwrap();
    let baseline = rss_kb(pid);

    let mut after_rounds = Vec::new();
    let mut peak = baseline;
    let mut displaced_before = 0;
    for round in 1..=ROUNDS {
        let t_open = Instant::now();
        let held = hold(addr).await;
        let opened = t_open.elapsed();
        let during = telemetry_health(addr).await;
        let open_now = during["connections"].as_u64().unwrap();
        let displaced = during["displaced"].as_u64().unwrap() - displaced_before;
        displaced_before += displaced;
        peak = peak.max(rss_kb(pid));
        // Each client stays within its share, and none of them is busy: nothing is refused,
        // every connection beyond the cap displaces the one idle longest.
        assert_eq!(
            during["connections_refused"]["counts"],
            serde_json::json!({}),
            "{during}"
        );
        assert!(
            open_now > 1 && open_now + displaced >= HELD as u64,
            "{open_now} open and {displaced} displaced of {HELD} in round {round}: {during}"
        );
        println!(
            "hold: round {round}: {HELD} half-open connections from {SOURCES} addresses opened \
             in {:.1} s; {open_now} open on the server, {displaced} displaced",
            opened.as_secs_f64()
        );
        if round == 1 {
            estop_while_held(addr).await;
        }
        drop(held);
        let t_close = Instant::now();
        while open_connections(addr).await > 1 {
            assert!(
                t_close.elapsed() < Duration::from_secs(10),
                "the connections were not all gone within 10 s"
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
        after_rounds.push(rss_kb(pid));
    }
    let end = state(addr).await;
    let seq_after = end["seq"].as_u64().unwrap();
    let after = *after_rounds.last().unwrap();
    let limit = baseline + ((baseline as f64 * RSS_GROWTH) as u64).max(RSS_SLACK_KB);
    println!(
        "hold: VmRSS baseline {baseline} kB, peak {peak} kB (+{} kB), after each round {:?} kB; \
         at the end +{} kB (limit {limit} kB)",
        peak.saturating_sub(baseline),
        after_rounds,
        after.saturating_sub(baseline)
    );
    println!(
        "hold: telemetry health at the end: {}",
        end["health"]["telemetry"]
    );
    assert!(
        seq_after > seq_before,
        "states went on: seq {seq_before} → {seq_after}"
    );
    assert!(
        after <= limit,
        "RSS {after} kB after the clients left; baseline {baseline} kB, limit {limit} kB"
    );
    let growth = after.saturating_sub(after_rounds[0]);
    assert!(
        growth <= ROUND_SLACK_KB,
        "RSS grew by {growth} kB from round 1 to round {ROUNDS}: the memory of gone clients \
         is not reused"
    );
}

/// Opens [`HELD`] connections that each send half a request header.
async fn hold(addr: SocketAddr) -> Vec<TcpStream> {
    let mut held = Vec::with_capacity(HELD);
    for i in 0..HELD {
        let from = IpAddr::V4(Ipv4Addr::new(127, 0, 0, 10 + (i % SOURCES) as u8));
        let socket = TcpSocket::new_v4().unwrap();
        socket.bind(SocketAddr::new(from, 0)).unwrap();
        let mut conn = socket.connect(addr).await.unwrap();
        // A displaced connection may be closed before this write; that is what it is for.
        let _ = conn
            .write_all(b"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\nUser-Ag")
            .await;
        held.push(conn);
    }
    held
}

async fn estop_while_held(addr: SocketAddr) {
    let t_stop = Instant::now();
    let (status, ack) = call(
        addr,
        "POST",
        "/api/command",
        r#"{"cmd":"estop","id":"hold"}"#,
    )
    .await;
    let took = t_stop.elapsed();
    assert_eq!(
        status, 200,
        "e-stop while {HELD} connections are held: {ack}"
    );
    assert_eq!(
        (
            ack["type"].as_str(),
            ack["cmd"].as_str(),
            ack["id"].as_str()
        ),
        (Some("ack"), Some("estop"), Some("hold")),
        "{ack}"
    );
    assert_eq!(
        state(addr).await["estop"],
        true,
        "the state shows the e-stop"
    );
    println!(
        "hold: e-stop acknowledged in {:.0} ms while they were held",
        took.as_secs_f64() * 1e3
    );
}
