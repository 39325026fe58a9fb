//! The dashboard WebSocket with a real client (tokio-tungstenite) against a server bound to
//! port 0 on a fabricated bus.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

mod common;

use common::Stack;
use futures_util::{SinkExt, StreamExt};
use scout_telemetry::TelemetryOptions;
use scout_types::Stamp;
use serde_json::{Value, json};
use std::time::{Duration, Instant};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::{Error as WsError, Message};
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream, connect_async};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

async fn connect(url: &str) -> Ws {
    connect_async(url).await.unwrap().0
}

/// The next message of `type` (skipping the others), within 5 s.
async fn next_of(ws: &mut Ws, kind: &str) -> Value {
    tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            match ws.next().await {
                Some(Ok(Message::Text(t))) => {
                    let v: Value = serde_json::from_str(t.as_str()).unwrap();
                    if v["type"] == kind {
                        return v;
                    }
                }
                Some(Ok(_)) => {}
                other => panic!("socket ended: {other:?}"),
            }
        }
    })
    .await
    .unwrap_or_else(|_| panic!("no {kind} message within 5 s"))
}

/// Sends a command and returns its reply (ack or error), skipping states.
async fn command(ws: &mut Ws, cmd: &str) -> Value {
    ws.send(Message::text(cmd)).await.unwrap();
    tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            if let Some(Ok(Message::Text(t))) = ws.next().await {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if v["type"] == "ack" || v["type"] == "error" {
                    return v;
                }
            }
        }
    })
    .await
    .expect("a reply within 5 s")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn state_arrives_with_271_ranges() {
    let s = Stack::start(TelemetryOptions::local());
    s.senders.scan.send_replace(Some(common::scan(1)));
    s.senders.sensors.send_replace(Some(common::sensors(1)));
    let mut ws = connect(&s.ws_url("")).await;
    let mut state = next_of(&mut ws, "state").await;
    while state["scan"].is_null() {
        state = next_of(&mut ws, "state").await;
    }
    assert_eq!(state["scan"]["ranges_m"].as_array().unwrap().len(), 271);
    assert_eq!(state["schema"], scout_telemetry::SCHEMA_VERSION);
    assert_eq!(state["currents_a"]["motors"], 2.01);
    // States keep coming at the configured rate (15 Hz): 10 arrive well within 2 s.
    let t0 = Instant::now();
    let first = state["seq"].as_u64().unwrap();
    let mut last = first;
    while last < first + 10 {
        last = next_of(&mut ws, "state").await["seq"].as_u64().unwrap();
    }
    let elapsed = t0.elapsed();
    assert!(
        elapsed < Duration::from_secs(2),
        "10 states took {elapsed:?}"
    );
    assert!(
        elapsed > Duration::from_millis(400),
        "10 states in {elapsed:?}: faster than 15 Hz"
    );
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_plan_rides_in_the_state_and_the_map_comes_on_its_own() {
    let s = Stack::start(TelemetryOptions::local());
    let mut ws = connect(&s.ws_url("")).await;
    // Once a state arrives the client is subscribed, and maps are built for it.
    next_of(&mut ws, "state").await;
    s.senders.odometry.send_replace(Some(common::odometry(4)));
    s.senders.plan.send_replace(Some(common::plan(0.2)));
    let image = common::map_image();
    s.senders.map.send_replace(Some(image.clone()));

    let map = next_of(&mut ws, "map").await;
    assert_eq!(
        (map["width"].as_u64(), map["height"].as_u64()),
        (Some(400), Some(400))
    );
    assert_eq!(map["cell_m"], 0.05);
    assert_eq!(map["origin"], json!([-10.0, -10.0]));
    let b64 = map["cells_b64"].as_str().unwrap();
    assert_eq!(
        b64.len(),
        160_000usize.div_ceil(3) * 4,
        "every cell, base64"
    );
    assert_eq!(b64, scout_telemetry::map::base64(&image.cells));
    assert!(map.get("seq").is_none(), "a map is not a state");

    let mut state = next_of(&mut ws, "state").await;
    while state["plan"].is_null() || state["odometry"].is_null() {
        state = next_of(&mut ws, "state").await;
    }
    let plan = &state["plan"];
    assert_eq!(plan["state"], "ok");
    assert_eq!(plan["path"].as_array().unwrap().len(), 20);
    assert_eq!(plan["carrot"], json!([0.7, 0.2]));
    assert_eq!(plan["cost"], 3.2);
    assert!((state["odometry"]["x_m"].as_f64().unwrap() - 0.2).abs() < 1e-9);
    assert!(
        state.get("map").is_none(),
        "the map never rides in a state frame"
    );

    // A client that connects later gets the last map at once, not a second later.
    let mut late = connect(&s.ws_url("")).await;
    let again = next_of(&mut late, "map").await;
    assert_eq!(again["cells_b64"], map["cells_b64"]);

    // No path: the state says so, with the reason.
    s.senders.plan.send_replace(Some(std::sync::Arc::new(
        scout_types::plan::Plan::without_path(
            Stamp::now(),
            scout_types::plan::PlanState::NoPath {
                reason: "enclosed: no free or unknown cell leads toward the goal".into(),
            },
        ),
    )));
    let mut state = next_of(&mut ws, "state").await;
    while state["plan"]["state"] != "no_path" {
        state = next_of(&mut ws, "state").await;
    }
    assert!(
        state["plan"]["reason"]
            .as_str()
            .unwrap()
            .starts_with("enclosed")
    );
    assert_eq!(state["plan"]["path"], json!([]));
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_command_works() {
    let s = Stack::start(TelemetryOptions::local());
    let mut ws = connect(&s.ws_url("")).await;

    let r = command(
        &mut ws,
        r#"{"cmd":"set_goal","lat":48.1,"lon":11.6,"id":1}"#,
    )
    .await;
    assert_eq!(
        (r["type"].as_str(), r["cmd"].as_str(), r["id"].as_i64()),
        (Some("ack"), Some("set_goal"), Some(1))
    );
    let m = s.bus.mission.borrow().clone();
    assert_eq!(m.waypoints.len(), 1);
    assert_eq!(
        (m.waypoints[0].lat_deg, m.waypoints[0].lon_deg),
        (48.1, 11.6)
    );

    let r = command(
        &mut ws,
        r#"{"cmd":"set_waypoints","points":[[48.1,11.6],[48.2,11.7],[48.3,11.8]]}"#,
    )
    .await;
    assert_eq!(r["type"], "ack", "{r}");
    assert_eq!(s.bus.mission.borrow().waypoints.len(), 3);
    assert!(s.bus.mission.borrow().revision > m.revision);

    let r = command(
        &mut ws,
        r#"{"cmd":"set_param","key":"fuzzy.k_a","value":0.55}"#,
    )
    .await;
    assert_eq!(
        (r["type"].as_str(), r["value"].as_f64()),
        (Some("ack"), Some(0.55)),
        "{r}"
    );
    assert_eq!(s.bus.config.borrow().fuzzy.k_a, 0.55);
    // An integer key takes an integer.
    let r = command(
        &mut ws,
        r#"{"cmd":"set_param","key":"gps.min_satellites","value":7}"#,
    )
    .await;
    assert_eq!(r["type"], "ack", "{r}");
    assert_eq!(s.bus.config.borrow().gps.min_satellites, 7);

    let r = command(&mut ws, r#"{"cmd":"estop"}"#).await;
    assert_eq!(
        (r["type"].as_str(), r["estop"].as_bool()),
        (Some("ack"), Some(true))
    );
    assert!(s.bus.estop.borrow().engaged);
    // The next state says so.
    let mut st = next_of(&mut ws, "state").await;
    while st["estop"] != true {
        st = next_of(&mut ws, "state").await;
    }

    let r = command(&mut ws, r#"{"cmd":"resume"}"#).await;
    assert_eq!(r["type"], "ack");
    assert!(!s.bus.estop.borrow().engaged);

    let r = command(&mut ws, r#"{"cmd":"set_waypoints","points":[]}"#).await;
    assert_eq!(r["type"], "ack");
    assert!(s.bus.mission.borrow().waypoints.is_empty());
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_or_out_of_range_commands_get_an_error_and_change_nothing() {
    let s = Stack::start(TelemetryOptions::local());
    let mut ws = connect(&s.ws_url("")).await;
    command(&mut ws, r#"{"cmd":"set_goal","lat":48.1,"lon":11.6}"#).await;
    let mission = s.bus.mission.borrow().clone();
    let config = s.bus.config.borrow().clone();
    let estop = *s.bus.estop.borrow();

    let cases: &[(&str, Option<&str>, &str)] = &[
        ("not json", None, "not JSON"),
        ("[]", None, "JSON object"),
        (r#"{"lat":1,"lon":2}"#, None, "missing \"cmd\""),
        (r#"{"cmd":7}"#, None, "must be a string"),
        (r#"{"cmd":"launch"}"#, Some("launch"), "unknown command"),
        (
            r#"{"cmd":"set_goal","lat":90.5,"lon":0}"#,
            Some("set_goal"),
            "lat 90.5 is out of range",
        ),
        (
            r#"{"cmd":"set_goal","lat":0,"lon":181}"#,
            Some("set_goal"),
            "lon 181 is out of range",
        ),
        (
            r#"{"cmd":"set_goal","lat":"48","lon":11}"#,
            Some("set_goal"),
            "lat must be a number",
        ),
        (
            r#"{"cmd":"set_goal","lat":48}"#,
            Some("set_goal"),
            "missing \"lon\"",
        ),
        (
            r#"{"cmd":"set_goal","lat":48,"lon":11,"alt":3}"#,
            Some("set_goal"),
            "unexpected field \"alt\"",
        ),
        (
            r#"{"cmd":"set_waypoints"}"#,
            Some("set_waypoints"),
            "missing \"points\"",
        ),
        (
            r#"{"cmd":"set_waypoints","points":[[48,11],[48,"x"]]}"#,
            Some("set_waypoints"),
            "points[1]",
        ),
        (
            r#"{"cmd":"set_waypoints","points":[[48,11],[-91,11]]}"#,
            Some("set_waypoints"),
            "points[1]: lat -91",
        ),
        (
            r#"{"cmd":"set_param","key":"fuzzy.k_a","value":-3}"#,
            Some("set_param"),
            "out of range",
        ),
        (
            r#"{"cmd":"set_param","key":"fuzzy.k_a","value":"big"}"#,
            Some("set_param"),
            "expected a number",
        ),
        (
            r#"{"cmd":"set_param","key":"fuzzy.kk_a","value":0.5}"#,
            Some("set_param"),
            "unknown key",
        ),
        (
            r#"{"cmd":"set_param","key":"telemetry.http_bind","value":1}"#,
            Some("set_param"),
            "cannot be changed while running",
        ),
        (
            r#"{"cmd":"set_param","key":"speed.dto_min_m","value":9.5}"#,
            Some("set_param"),
            "speed",
        ),
        (
            r#"{"cmd":"set_param","value":1}"#,
            Some("set_param"),
            "missing \"key\"",
        ),
        (
            r#"{"cmd":"estop","force":true}"#,
            Some("estop"),
            "unexpected field",
        ),
        (
            r#"{"cmd":"resume","now":1}"#,
            Some("resume"),
            "unexpected field",
        ),
    ];
    for (text, cmd, needle) in cases {
        let r = command(&mut ws, text).await;
        assert_eq!(r["type"], "error", "{text} -> {r}");
        assert_eq!(r["cmd"].as_str(), *cmd, "{text} -> {r}");
        let msg = r["message"].as_str().unwrap();
        assert!(
            msg.contains(needle),
            "{text}: message {msg:?} should contain {needle:?}"
        );
    }
    // A binary frame is refused too.
    ws.send(Message::binary(vec![1u8, 2, 3])).await.unwrap();
    let r = next_of(&mut ws, "error").await;
    assert!(r["message"].as_str().unwrap().contains("binary"));

    assert_eq!(*s.bus.mission.borrow(), mission, "mission unchanged");
    assert_eq!(**s.bus.config.borrow(), *config, "config unchanged");
    assert_eq!(*s.bus.estop.borrow(), estop, "e-stop unchanged");
    // The counts reach the bus's telemetry health channel.
    let h = s.bus.telemetry_health.borrow().clone();
    assert_eq!(h.commands_refused.total(), cases.len() as u64 + 1, "{h:?}");
    assert_eq!(h.commands_ok, 1);
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn token_enforced_on_http_and_websocket() {
    let mut opts = TelemetryOptions::local();
    opts.token = Some("tok-123".into());
    let s = Stack::start(opts);
    let addr = s.handle.http_addr();

    // HTTP: none, wrong, right (query and header).
    let http = |path: &str, auth: Option<&str>| {
        let path = path.to_owned();
        let auth = auth.map(str::to_owned);
        async move {
            let mut stream = TcpStream::connect(addr).await.unwrap();
            let auth = auth
                .map(|a| format!("Authorization: Bearer {a}\r\n"))
                .unwrap_or_default();
            let req = format!("GET {path} HTTP/1.1\r\nHost: x\r\n{auth}Connection: close\r\n\r\n");
            tokio::io::AsyncWriteExt::write_all(&mut stream, req.as_bytes())
                .await
                .unwrap();
            let mut buf = Vec::new();
            tokio::io::AsyncReadExt::read_to_end(&mut stream, &mut buf)
                .await
                .unwrap();
            let text = String::from_utf8_lossy(&buf).into_owned();
            text.split(' ').nth(1).unwrap_or("").parse::<u16>().unwrap()
        }
    };
    assert_eq!(http("/api/state", None).await, 401);
    assert_eq!(http("/api/state?token=nope", None).await, 401);
    assert_eq!(http("/api/state", Some("nope")).await, 401);
    assert_eq!(http("/api/state?token=tok-123", None).await, 200);
    assert_eq!(http("/", Some("tok-123")).await, 200);

    // WebSocket: none and wrong are refused at the handshake.
    for url in [s.ws_url(""), s.ws_url("?token=wrong")] {
        match connect_async(&url).await {
            Err(WsError::Http(resp)) => assert_eq!(resp.status(), 401, "{url}"),
            other => panic!("{url}: expected 401, got {other:?}"),
        }
    }
    // Right, by query and by header; and an e-stop through it works.
    let mut ws = connect(&s.ws_url("?token=tok-123")).await;
    assert_eq!(command(&mut ws, r#"{"cmd":"estop"}"#).await["type"], "ack");
    let mut req = s.ws_url("").into_client_request().unwrap();
    req.headers_mut()
        .insert("Authorization", "Bearer tok-123".parse().unwrap());
    let (mut ws2, _) = connect_async(req).await.unwrap();
    assert_eq!(next_of(&mut ws2, "state").await["type"], "state");
    assert!(s.bus.estop.borrow().engaged);
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lan_bind_without_a_token_generates_one() {
    let mut opts = TelemetryOptions::local();
    opts.http_bind = "0.0.0.0:0".parse().unwrap();
    let s = Stack::start(opts);
    assert!(s.handle.token_generated());
    let token = s.handle.token().unwrap().to_owned();
    assert!(
        s.handle
            .dashboard_url()
            .ends_with(&format!("/?token={token}"))
    );
    let port = s.handle.http_addr().port();
    assert!(
        connect_async(format!("ws://127.0.0.1:{port}/ws"))
            .await
            .is_err()
    );
    connect_async(format!("ws://127.0.0.1:{port}/ws?token={token}"))
        .await
        .unwrap();
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn client_limit_is_enforced() {
    let mut opts = TelemetryOptions::local();
    opts.max_clients = 2;
    let s = Stack::start(opts);
    let _a = connect(&s.ws_url("")).await;
    let _b = connect(&s.ws_url("")).await;
    match connect_async(&s.ws_url("")).await {
        Err(WsError::Http(resp)) => assert_eq!(resp.status(), 503),
        other => panic!("expected 503, got {other:?}"),
    }
    drop(_a);
    // The place is given back once the server sees the close.
    let mut ok = false;
    for _ in 0..50 {
        tokio::time::sleep(Duration::from_millis(20)).await;
        if connect_async(&s.ws_url("")).await.is_ok() {
            ok = true;
            break;
        }
    }
    assert!(ok, "a place frees up when a client leaves");
    s.stop().await;
}

fn percentile(v: &mut [Duration], p: f64) -> Duration {
    v.sort();
    v[((v.len() - 1) as f64 * p) as usize]
}

/// One watch publish (what the laser actor does) plus one state broadcast (what the
/// telemetry task does), timed.
fn publish_once(s: &Stack, i: u16) -> Duration {
    let t = Instant::now();
    s.senders.scan.send_replace(Some(common::scan(i)));
    s.handle.app().publish_state(Stamp::now());
    t.elapsed()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn many_clients_and_a_stalled_one_never_delay_publishing() {
    let mut opts = TelemetryOptions::local();
    opts.send_timeout = Duration::from_millis(300);
    // All 51 come from this one machine, beyond one client's default share.
    opts.max_connections_per_ip = 64;
    let s = Stack::start(opts);
    s.senders.sensors.send_replace(Some(common::sensors(1)));

    let mut alone: Vec<Duration> = (0..300).map(|i| publish_once(&s, i)).collect();

    // 50 readers, and one client that never reads.
    let mut readers = Vec::new();
    let (seen_tx, seen_rx) = tokio::sync::watch::channel(0u64);
    let seen_tx = std::sync::Arc::new(seen_tx);
    for _ in 0..50 {
        let mut ws = connect(&s.ws_url("")).await;
        let seen = seen_tx.clone();
        readers.push(tokio::spawn(async move {
            let mut count = 0u64;
            while let Some(Ok(m)) = ws.next().await {
                if m.is_text() {
                    count += 1;
                    seen.send_modify(|n| *n += 1);
                }
            }
            count
        }));
    }
    let stalled = connect(&s.ws_url("")).await;
    assert_eq!(s.handle.app().clients(), 51);

    let mut crowded = Vec::new();
    for i in 0..3000u16 {
        crowded.push(publish_once(&s, i));
        if i % 10 == 0 {
            // Let the client tasks run, as the real control loop would between scans.
            tokio::task::yield_now().await;
        }
    }
    let a50 = percentile(&mut alone, 0.5);
    let a99 = percentile(&mut alone, 0.99);
    let c50 = percentile(&mut crowded, 0.5);
    let c99 = percentile(&mut crowded, 0.99);
    eprintln!(
        "publish (watch send + state broadcast): alone p50 {a50:?} p99 {a99:?}; \
         with 50 clients + 1 stalled p50 {c50:?} p99 {c99:?}"
    );
    // Publishing does not wait for any client: the median stays in the same range.
    assert!(
        c50 < a50 * 4 + Duration::from_micros(500),
        "p50 {a50:?} alone vs {c50:?} crowded"
    );
    // The tail is scheduling noise of a 2-core machine shared with 51 client tasks (and
    // builds); it only has to stay far below a scan period (66 ms).
    assert!(c99 < Duration::from_millis(50), "p99 {c99:?} with clients");

    // The readers got states; the stalled client is dropped after its send timeout while
    // the others stay.
    assert!(*seen_rx.borrow() > 50, "readers received states");
    let mut dropped = false;
    for _ in 0..100 {
        for i in 0..200u16 {
            publish_once(&s, i);
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
        if s.handle.app().clients() == 50 {
            dropped = true;
            break;
        }
    }
    assert!(
        dropped,
        "the client that never reads is dropped ({} left)",
        s.handle.app().clients()
    );
    let h = s.handle.app().commander().health().get();
    assert!(h.dropped_states > 0, "slow clients skip states: {h:?}");
    assert_eq!(h.timed_out, 1, "the stalled client is counted: {h:?}");
    drop(stalled);
    s.stop().await;
    for r in readers {
        assert!(r.await.unwrap() > 0);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_command_too_large_is_refused_and_counted() {
    let mut opts = TelemetryOptions::local();
    opts.max_command_bytes = 1024;
    let s = Stack::start(opts);
    let mut ws = connect(&s.ws_url("")).await;
    let big = json!({"cmd": "set_waypoints", "points": vec![[48.0, 11.0]; 200]}).to_string();
    assert!(big.len() > 1024);
    let _ = ws.send(Message::text(big)).await;
    // The server closes this connection; nothing changed, and it is counted.
    let mut closed = false;
    for _ in 0..100 {
        match tokio::time::timeout(Duration::from_millis(50), ws.next()).await {
            Ok(None) | Ok(Some(Err(_))) | Ok(Some(Ok(Message::Close(_)))) => {
                closed = true;
                break;
            }
            _ => {}
        }
    }
    assert!(closed);
    assert!(s.bus.mission.borrow().waypoints.is_empty());
    let h = s.handle.app().commander().health().get();
    assert_eq!(
        h.commands_refused.counts.get("too_large"),
        Some(&1),
        "{h:?}"
    );
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn after_a_burst_the_estop_is_acknowledged_and_every_dropped_reply_is_counted() {
    let s = Stack::start(TelemetryOptions::local());
    let mut ws = connect(&s.ws_url("")).await;
    const BURST: u64 = 1000;
    for i in 0..BURST {
        let goal = json!({"cmd": "set_goal", "lat": 48.0, "lon": 11.0, "id": i});
        ws.feed(Message::text(goal.to_string())).await.unwrap();
    }
    ws.send(Message::text(r#"{"cmd":"estop","id":"stop"}"#))
        .await
        .unwrap();
    let mut acks = 0u64;
    let mut estop_acked = false;
    let settled = tokio::time::timeout(Duration::from_secs(10), async {
        loop {
            let dropped = s.handle.app().commander().health().get().dropped_replies;
            if estop_acked && acks + dropped == BURST {
                return dropped;
            }
            match tokio::time::timeout(Duration::from_millis(100), ws.next()).await {
                Ok(Some(Ok(Message::Text(t)))) => {
                    let v: Value = serde_json::from_str(t.as_str()).unwrap();
                    match (v["type"].as_str(), v["cmd"].as_str()) {
                        (Some("ack"), Some("estop")) => {
                            assert_eq!(v["id"], "stop");
                            estop_acked = true;
                        }
                        (Some("ack"), Some("set_goal")) => acks += 1,
                        (Some("state" | "map"), _) => {}
                        other => panic!("unexpected reply {other:?}: {v}"),
                    }
                }
                Ok(other) => panic!("socket ended: {other:?}"),
                Err(_) => {}
            }
        }
    })
    .await;
    let h = s.handle.app().commander().health().get();
    let dropped = settled.unwrap_or_else(|_| {
        panic!(
            "estop acked {estop_acked}, {acks} acks + {} dropped of {BURST}",
            h.dropped_replies
        )
    });
    assert!(s.bus.estop.borrow().engaged);
    assert_eq!(h.commands_ok, BURST + 1, "{h:?}");
    println!("burst of {BURST}: {acks} acks delivered, {dropped} dropped and counted");
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn api_state_seq_counts_states_even_with_no_websocket_client() {
    let mut opts = TelemetryOptions::local();
    opts.rate_hz = 20.0;
    let s = Stack::start(opts);
    let url = format!("http://{}/api/state", s.handle.http_addr());
    let seq = || async {
        let mut conn = TcpStream::connect(s.handle.http_addr()).await.unwrap();
        use tokio::io::{AsyncReadExt, AsyncWriteExt};
        conn.write_all(b"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
            .await
            .unwrap();
        let mut resp = String::new();
        conn.read_to_string(&mut resp).await.unwrap();
        let body = resp
            .split("\r\n\r\n")
            .nth(1)
            .unwrap_or_else(|| panic!("{url}: {resp}"));
        let v: Value = serde_json::from_str(body).unwrap();
        v["seq"].as_u64().unwrap()
    };
    tokio::time::sleep(Duration::from_millis(300)).await;
    let a = seq().await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let b = seq().await;
    assert!(a > 0 && b > a, "seq {a} then {b}");
    // A client that connects now counts no skips for the states nobody was sent.
    let mut ws = connect(&s.ws_url("")).await;
    let first = next_of(&mut ws, "state").await["seq"].as_u64().unwrap();
    let mut last = first;
    for _ in 0..3 {
        last = next_of(&mut ws, "state").await["seq"].as_u64().unwrap();
    }
    assert!(first >= b && last > first, "seq {first} .. {last}");
    let h = s.handle.app().commander().health().get();
    assert_eq!(h.dropped_states, 0, "{h:?}");
    s.stop().await;
}
