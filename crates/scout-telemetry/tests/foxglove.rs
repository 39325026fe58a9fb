//! The Foxglove WebSocket server: refuses a LAN bind without the opt-in; advertises the
//! topics, services and parameters; the goal service and parameter changes go through the
//! same validation as the web page.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

mod common;

use common::Stack;
use futures_util::{SinkExt, StreamExt};
use scout_telemetry::{FoxgloveOptions, TelemetryError, TelemetryHandle, TelemetryOptions};
use scout_types::bus;
use scout_types::config::Config;
use serde_json::{Value, json};
use std::time::Duration;
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream, connect_async};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

fn with_foxglove() -> TelemetryOptions {
    let mut o = TelemetryOptions::local();
    o.foxglove = Some(FoxgloveOptions {
        bind: "127.0.0.1:0".parse().unwrap(),
        allow_remote: false,
    });
    o
}

async fn fox_connect(s: &Stack) -> Ws {
    let addr = s.handle.foxglove_addr().await.expect("foxglove listening");
    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    connect_async(req).await.unwrap().0
}

/// The next JSON message with `op`, within 5 s.
async fn next_op(ws: &mut Ws, op: &str) -> Value {
    tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            match ws.next().await {
                Some(Ok(Message::Text(t))) => {
                    let v: Value = serde_json::from_str(t.as_str()).unwrap();
                    if v["op"] == op {
                        return v;
                    }
                }
                Some(Ok(_)) => {}
                other => panic!("socket ended: {other:?}"),
            }
        }
    })
    .await
    .unwrap_or_else(|_| panic!("no {op} within 5 s"))
}

async fn next_binary(ws: &mut Ws, opcode: u8) -> Vec<u8> {
    tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            if let Some(Ok(Message::Binary(b))) = ws.next().await
                && b.first() == Some(&opcode)
            {
                return b.to_vec();
            }
        }
    })
    .await
    .expect("binary message within 5 s")
}

fn service_call(service_id: u32, call_id: u32, payload: &str) -> Message {
    let mut b = vec![2u8];
    b.extend(service_id.to_le_bytes());
    b.extend(call_id.to_le_bytes());
    b.extend(4u32.to_le_bytes());
    b.extend(b"json");
    b.extend(payload.as_bytes());
    Message::binary(b)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lan_bind_is_refused_without_the_opt_in() {
    let (bus, controls, senders) = bus::channels(Config::default(), scout_types::Stamp::now());
    let mut o = TelemetryOptions::local();
    o.foxglove = Some(FoxgloveOptions {
        bind: "0.0.0.0:0".parse().unwrap(),
        allow_remote: false,
    });
    let tracker = TaskTracker::new();
    let err = TelemetryHandle::spawn(
        &tracker,
        CancellationToken::new(),
        bus,
        controls,
        senders.telemetry_health,
        o,
    )
    .unwrap_err();
    assert!(
        matches!(err, TelemetryError::FoxgloveRemoteRefused { .. }),
        "{err}"
    );
    assert!(err.to_string().contains("foxglove_allow_remote"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn topics_services_and_parameters() {
    let s = Stack::start(with_foxglove());
    let mut ws = fox_connect(&s).await;
    let info = next_op(&mut ws, "serverInfo").await;
    let caps: Vec<&str> = info["capabilities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    for c in ["parameters", "services"] {
        assert!(caps.contains(&c), "{caps:?}");
    }
    let adv = next_op(&mut ws, "advertise").await;
    let channels = adv["channels"].as_array().unwrap();
    let topic = |name: &str| channels.iter().find(|c| c["topic"] == name).cloned();
    for name in scout_telemetry::fox::TOPIC_NAMES {
        assert!(topic(name).is_some(), "{name} not advertised");
    }
    assert_eq!(topic("/scan").unwrap()["schemaName"], "foxglove.LaserScan");
    assert_eq!(topic("/gps").unwrap()["schemaName"], "foxglove.LocationFix");
    let services = next_op(&mut ws, "advertiseServices").await;
    let set_goal = services["services"]
        .as_array()
        .unwrap()
        .iter()
        .find(|sv| sv["name"] == "/set_goal")
        .expect("/set_goal advertised")["id"]
        .as_u64()
        .unwrap() as u32;

    // Subscribe to /scan and receive a scan.
    let scan_id = topic("/scan").unwrap()["id"].as_u64().unwrap();
    ws.send(Message::text(
        json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": scan_id}]}).to_string(),
    ))
    .await
    .unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    s.senders.scan.send_replace(Some(common::scan(3)));
    let data = next_binary(&mut ws, 1).await;
    assert!(
        data.len() > 271 * 8,
        "a LaserScan of 271 doubles ({} bytes)",
        data.len()
    );

    // The goal service: valid, then out of range (refused, nothing changed).
    ws.send(service_call(set_goal, 1, r#"{"lat":48.2,"lon":11.6}"#))
        .await
        .unwrap();
    let resp = next_binary(&mut ws, 3).await;
    let body = String::from_utf8_lossy(&resp[1 + 12 + 4..]).into_owned();
    assert!(body.contains("\"ack\""), "{body}");
    assert_eq!(s.bus.mission.borrow().waypoints[0].lat_deg, 48.2);
    ws.send(service_call(set_goal, 2, r#"{"lat":100,"lon":11.6}"#))
        .await
        .unwrap();
    let fail = next_op(&mut ws, "serviceCallFailure").await;
    assert!(
        fail["message"].as_str().unwrap().contains("lat 100"),
        "{fail}"
    );
    assert_eq!(s.bus.mission.borrow().waypoints[0].lat_deg, 48.2);

    // Parameters: get lists the live keys; set goes through Config::with_param.
    ws.send(Message::text(
        json!({"op": "getParameters", "parameterNames": [], "id": "g"}).to_string(),
    ))
    .await
    .unwrap();
    let vals = next_op(&mut ws, "parameterValues").await;
    let live = scout_types::config::specs().filter(|s| s.live).count();
    assert_eq!(vals["parameters"].as_array().unwrap().len(), live);
    ws.send(Message::text(
        json!({"op": "setParameters", "parameters": [{"name": "fuzzy.k_a", "value": 0.65}], "id": "s1"}).to_string(),
    ))
    .await
    .unwrap();
    let vals = next_op(&mut ws, "parameterValues").await;
    assert_eq!(vals["parameters"][0]["value"], 0.65, "{vals}");
    assert_eq!(s.bus.config.borrow().fuzzy.k_a, 0.65);
    ws.send(Message::text(
        json!({"op": "setParameters", "parameters": [{"name": "fuzzy.k_a", "value": 50.0}], "id": "s2"}).to_string(),
    ))
    .await
    .unwrap();
    let status = next_op(&mut ws, "status").await;
    assert!(
        status["message"].as_str().unwrap().contains("out of range"),
        "{status}"
    );
    assert_eq!(
        s.bus.config.borrow().fuzzy.k_a,
        0.65,
        "refused value not applied"
    );
    let h = s.handle.app().commander().health().get();
    assert_eq!(h.commands_refused.total(), 2, "{h:?}");
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_map_is_a_grid_and_the_path_a_scene_in_odom() {
    let s = Stack::start(with_foxglove());
    let mut ws = fox_connect(&s).await;
    let adv = next_op(&mut ws, "advertise").await;
    let channels = adv["channels"].as_array().unwrap();
    let topic = |name: &str| {
        channels
            .iter()
            .find(|c| c["topic"] == name)
            .cloned()
            .unwrap_or_else(|| panic!("{name} not advertised"))
    };
    assert_eq!(topic("/map")["schemaName"], "foxglove.Grid");
    assert_eq!(topic("/plan/markers")["schemaName"], "foxglove.SceneUpdate");
    assert_eq!(topic("/plan")["encoding"], "json");
    let subs: Vec<Value> = ["/map", "/plan/markers", "/plan", "/tf"]
        .iter()
        .enumerate()
        .map(|(i, t)| json!({"id": i + 1, "channelId": topic(t)["id"]}))
        .collect();
    ws.send(Message::text(
        json!({"op": "subscribe", "subscriptions": subs}).to_string(),
    ))
    .await
    .unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    s.senders.odometry.send_replace(Some(common::odometry(4)));
    s.senders.plan.send_replace(Some(common::plan(0.2)));
    s.senders.map.send_replace(Some(common::map_image()));

    // Message data: opcode 1, subscription id (u32), log time (u64), payload.
    let mut got: std::collections::BTreeMap<u32, Vec<u8>> = Default::default();
    while got.len() < 4 {
        let b = next_binary(&mut ws, 1).await;
        let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
        let payload = b[13..].to_vec();
        // /tf also carries base_link → laser once a second; wait for the robot's pose.
        if sub == 4 && !payload.windows(4).any(|w| w == b"odom") {
            continue;
        }
        got.insert(sub, payload);
    }
    // The grid carries every cell (protobuf: the 160 000 bytes plus the header fields).
    assert!(got[&1].len() > 160_000, "grid of {} bytes", got[&1].len());
    assert!(
        got[&1].windows(4).any(|w| w == b"odom"),
        "the grid is in the odom frame"
    );
    assert!(got[&2].windows(4).any(|w| w == b"odom"), "scene in odom");
    let plan: scout_types::plan::Plan = serde_json::from_slice(&got[&3]).unwrap();
    assert_eq!(plan.path.len(), 20);
    assert_eq!(plan.carrot, Some([0.7, 0.2]));
    assert!(
        got[&4].windows(9).any(|w| w == b"base_link"),
        "odom → base_link on /tf"
    );
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn foxglove_connections_are_capped_and_places_come_back() {
    let mut opts = with_foxglove();
    opts.foxglove_max_clients = 2;
    let s = Stack::start(opts);
    let a = fox_connect(&s).await;
    let _b = fox_connect(&s).await;
    let addr = s.handle.foxglove_addr().await.unwrap();
    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    assert!(
        connect_async(req.clone()).await.is_err(),
        "a third is refused"
    );
    let h = s.handle.app().commander().health().get();
    assert_eq!(
        h.connections_refused.counts.get("foxglove_max_clients"),
        Some(&1),
        "{h:?}"
    );
    assert!(
        h.connections_refused
            .last_message
            .as_deref()
            .is_some_and(|m| m.contains("telemetry.foxglove_max_clients")),
        "{h:?}"
    );
    drop(a);
    let mut ok = false;
    for _ in 0..100 {
        tokio::time::sleep(Duration::from_millis(20)).await;
        if connect_async(req.clone()).await.is_ok() {
            ok = true;
            break;
        }
    }
    assert!(ok, "a place frees up when a Foxglove client leaves");
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unfinished_foxglove_handshake_is_closed_and_counted() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut opts = with_foxglove();
    opts.header_timeout = Duration::from_millis(300);
    let s = Stack::start(opts);
    let addr = s.handle.foxglove_addr().await.unwrap();
    let mut half = TcpStream::connect(addr).await.unwrap();
    half.write_all(b"GET / HTTP/1.1\r\nHost: 127.0")
        .await
        .unwrap();
    let mut buf = [0u8; 64];
    let n = tokio::time::timeout(Duration::from_secs(3), half.read(&mut buf))
        .await
        .expect("closed within 3 s")
        .unwrap_or(0);
    assert_eq!(n, 0, "closed without an answer");
    let mut timed_out = 0;
    for _ in 0..50 {
        timed_out = s.handle.app().commander().health().get().timed_out;
        if timed_out > 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(timed_out, 1);
    // A real client still gets in.
    let _ws = fox_connect(&s).await;
    s.stop().await;
}
