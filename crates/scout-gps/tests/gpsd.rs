//! The gpsd source against a fake gpsd on a loopback listener: the watch request, gpsd's JSON
//! lines kept out of the NMEA, reconnecting when gpsd closes or is not there yet, and a gpsd
//! that goes away mid-run seen by the GPS actor as a GPS outage.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

use scout_gps::gpsd::WATCH_NMEA;
use scout_gps::{GpsChannels, GpsHandle, gpsd_source};
use scout_types::config::Config;
use scout_types::health::{GpsHealth, GpsSourceHealth, LinkState};
use scout_types::{GoalDirection, GoalState, Mission, NmeaChunk, Stamp};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{broadcast, mpsc, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

const VERSION: &str = "{\"class\":\"VERSION\",\"release\":\"3.22\",\"rev\":\"3.22\",\"proto_major\":3,\"proto_minor\":14}\r\n";
const DEVICES: &str = "{\"class\":\"DEVICES\",\"devices\":[{\"class\":\"DEVICE\",\"path\":\"/dev/ttyACM0\",\"driver\":\"NMEA0183\",\"activated\":\"2026-12-18T18:00:59.906Z\",\"native\":0,\"bps\":9600}]}\r\n";
const WATCH: &str = "{\"class\":\"WATCH\",\"enable\":true,\"json\":false,\"nmea\":true,\"raw\":0,\"scaled\":false,\"timing\":false,\"split24\":false,\"pps\":false}\r\n";

fn sentence(body: &str) -> String {
    let cs = body.bytes().fold(0u8, |c, b| c ^ b);
    format!("${body}*{cs:02X}\r\n")
}

/// One epoch (GGA + RMC) at UTC second `t`, at 51°N 7°E.
fn epoch(t: u32) -> String {
    let time = format!("{:02}{:02}{:02}.00", t / 3600, t / 60 % 60, t % 60);
    sentence(&format!(
        "GNGGA,{time},5100.0000,N,00700.0000,E,1,12,0.8,60.0,M,47.0,M,,"
    )) + &sentence(&format!(
        "GNRMC,{time},A,5100.0000,N,00700.0000,E,0.0,0.0,181226,,,A"
    ))
}

/// Serves one client as gpsd does: waits for the watch request (returned), answers with
/// VERSION, DEVICES and WATCH, writes `nmea` in two pieces split inside a sentence, and
/// closes.
async fn serve_once(listener: &TcpListener, nmea: &str) -> String {
    let (stream, _) = listener.accept().await.unwrap();
    serve(stream, nmea, Duration::ZERO).await
}

async fn serve(stream: TcpStream, nmea: &str, linger: Duration) -> String {
    let mut stream = BufReader::new(stream);
    // gpsd greets before the client says anything.
    stream
        .get_mut()
        .write_all(VERSION.as_bytes())
        .await
        .unwrap();
    let mut request = String::new();
    stream.read_line(&mut request).await.unwrap();
    let s = stream.get_mut();
    s.write_all(format!("{DEVICES}{WATCH}").as_bytes())
        .await
        .unwrap();
    let (a, b) = nmea.split_at(nmea.len() / 2 + 3);
    s.write_all(a.as_bytes()).await.unwrap();
    s.flush().await.unwrap();
    tokio::time::sleep(Duration::from_millis(20)).await;
    s.write_all(b.as_bytes()).await.unwrap();
    s.flush().await.unwrap();
    tokio::time::sleep(linger).await;
    request
}

/// Collects chunks until `want` bytes came, or 10 s passed.
async fn collect(rx: &mut mpsc::Receiver<NmeaChunk>, want: usize) -> Vec<u8> {
    let mut got = Vec::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    while got.len() < want {
        match tokio::time::timeout_at(deadline, rx.recv()).await {
            Ok(Some(chunk)) => got.extend_from_slice(&chunk.bytes),
            _ => break,
        }
    }
    got
}

/// Waits (up to 10 s) until `pred` holds for the source's health, and returns it.
async fn wait_health(
    rx: &mut watch::Receiver<GpsSourceHealth>,
    pred: impl Fn(&GpsSourceHealth) -> bool,
) -> GpsSourceHealth {
    let h = tokio::time::timeout(Duration::from_secs(10), rx.wait_for(|h| pred(h)))
        .await
        .expect("health in time")
        .unwrap();
    h.clone()
}

#[tokio::test]
async fn only_nmea_reaches_the_actor_and_a_closed_connection_is_reopened() {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let (first, second) = (epoch(36_000) + &epoch(36_001), epoch(36_002));
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    let (tx, mut rx) = mpsc::channel(16);
    let mut health = gpsd_source(&tracker, token.clone(), addr.clone(), tx);
    let server = {
        let (first, second) = (first.clone(), second.clone());
        tokio::spawn(async move {
            let a = serve_once(&listener, &first).await;
            let b = serve_once(&listener, &second).await;
            (a, b, listener)
        })
    };
    let got = collect(&mut rx, first.len() + second.len()).await;
    assert_eq!(
        String::from_utf8_lossy(&got),
        first + &second,
        "the NMEA of both connections, without gpsd's JSON"
    );
    let (a, b, _listener) = server.await.unwrap();
    let request = std::str::from_utf8(WATCH_NMEA).unwrap();
    assert_eq!((a.as_str(), b.as_str()), (request, request));
    // The second close: counted, and the source waits to reconnect.
    let h = wait_health(&mut health, |h| {
        h.state == LinkState::Backoff && h.errors.counts.get("gpsd") == Some(&2)
    })
    .await;
    assert_eq!(h.source, format!("gpsd {addr}"));
    assert_eq!(h.reconnects, 1);
    assert_eq!(h.replies, 6, "VERSION, DEVICES and WATCH, twice");
    assert_eq!(h.device.as_deref(), Some("gpsd 3.22, /dev/ttyACM0"));
    assert_eq!(
        h.errors.last_message.as_deref(),
        Some(format!("gpsd at {addr} (gps.gpsd_addr): gpsd closed the connection").as_str())
    );
    token.cancel();
    tracker.close();
    tokio::time::timeout(Duration::from_secs(2), tracker.wait())
        .await
        .expect("source stops");
    assert_eq!(health.borrow().state, LinkState::Closed);
}

#[tokio::test]
async fn a_gpsd_not_there_yet_is_retried_until_it_listens() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    let (tx, mut rx) = mpsc::channel(16);
    let mut health = gpsd_source(&tracker, token.clone(), addr.clone(), tx);
    let h = wait_health(&mut health, |h| {
        h.state == LinkState::Backoff && h.errors.counts.get("gpsd") == Some(&2)
    })
    .await;
    let msg = h.errors.last_message.unwrap();
    assert!(
        msg.starts_with(&format!("gpsd at {addr} (gps.gpsd_addr): ")),
        "{msg}"
    );
    assert_eq!(h.device, None);
    // gpsd starts: the next attempt connects.
    let listener = TcpListener::bind(&addr).await.unwrap();
    let nmea = epoch(36_000);
    let server = tokio::spawn(async move {
        let (stream, _) = listener.accept().await.unwrap();
        serve(stream, &epoch(36_000), Duration::from_secs(60)).await
    });
    assert_eq!(collect(&mut rx, nmea.len()).await, nmea.as_bytes());
    let h = wait_health(&mut health, |h| h.state == LinkState::Connected).await;
    assert_eq!(h.reconnects, 0, "a first connection is no reconnect");
    token.cancel();
    server.abort();
    tracker.close();
    tokio::time::timeout(Duration::from_secs(2), tracker.wait())
        .await
        .expect("source stops");
}

#[tokio::test]
async fn gpsd_going_away_mid_run_is_a_gps_outage_for_the_actor() {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let mut config = Config::default();
    config.gps.trust_after_s = 0.0;
    config.gps.max_fix_age_s = 0.5;
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    let (_config_tx, config_rx) = watch::channel(Arc::new(config));
    let (nmea_tx, nmea_rx) = mpsc::channel(16);
    let source = gpsd_source(&tracker, token.clone(), addr.clone(), nmea_tx);
    let (_sensors, sensors_rx) = watch::channel(None);
    let (_mission, mission_rx) = watch::channel(Mission::default());
    let (fix_tx, mut fix) = watch::channel(None);
    let (goal_tx, _goal) = watch::channel(GoalDirection {
        stamp: Stamp::now(),
        state: GoalState::Idle,
    });
    let (health_tx, mut health) = watch::channel(GpsHealth::default());
    let (raw_tx, _raw) = broadcast::channel(64);
    let _gps = GpsHandle::spawn(
        &tracker,
        token.clone(),
        config_rx,
        GpsChannels {
            nmea: nmea_rx,
            source: Some(source),
            sensors: sensors_rx,
            pose: watch::channel(None).1,
            mission: mission_rx,
            fix: fix_tx,
            goal: goal_tx,
            health: health_tx,
            nmea_broadcast: Arc::new(raw_tx),
        },
    );
    // gpsd serves five epochs, then the daemon is gone for good (nothing listens any more).
    let nmea: String = (36_000..36_005).map(epoch).collect();
    serve_once(&listener, &nmea).await;
    drop(listener);
    let trusted = tokio::time::timeout(
        Duration::from_secs(5),
        fix.wait_for(|f| f.as_ref().is_some_and(|f| f.trusted)),
    )
    .await
    .expect("a trusted fix through gpsd")
    .unwrap()
    .clone()
    .unwrap();
    assert_eq!(trusted.satellites, Some(12));
    let during = tokio::time::timeout(
        Duration::from_secs(5),
        health.wait_for(|h| h.trusted && h.source.is_some()),
    )
    .await
    .expect("trusted, with the source's health")
    .unwrap()
    .clone();
    assert_eq!(during.errors.total(), 0, "gpsd's JSON is not bad NMEA");
    // The outage: the fix ages out, the source keeps trying, the actor keeps running.
    let after = tokio::time::timeout(
        Duration::from_secs(5),
        health.wait_for(|h| {
            !h.trusted
                && h.source
                    .as_ref()
                    .is_some_and(|s| s.errors.counts.get("gpsd").is_some_and(|&n| n >= 2))
        }),
    )
    .await
    .expect("untrusted, reconnecting")
    .unwrap()
    .clone();
    let s = after.source.unwrap();
    assert_ne!(s.state, LinkState::Connected);
    assert_eq!(s.device.as_deref(), Some("gpsd 3.22, /dev/ttyACM0"));
    assert_eq!(after.fixes, 5);
    assert!(!tracker.is_empty(), "the actor and the source still run");
    token.cancel();
    tracker.close();
    tokio::time::timeout(Duration::from_secs(2), tracker.wait())
        .await
        .expect("everything stops");
}
