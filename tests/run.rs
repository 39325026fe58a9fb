//! `scout run` against emulated devices on TCP loopback (the scanner as a TiM5xx would be
//! reached, the board as in the seed, the board's NMEA passed through): the pre-flight checks
//! pass, nothing drives before a goal is set, it drives once one is, and SIGTERM ends it with
//! a stop command to the board within a second.

#![allow(clippy::unwrap_used, clippy::expect_used)]
#![cfg(unix)]

use scout_arm::emulator::{self as board, BoardInputs, WheelCause, WheelCommand};
use scout_laser::emulator as tim;
use scout_sim::geo::Datum;
use scout_sim::geom::Vec2;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};

/// The emulated devices: a TiM on one port, the board on another; the board's wheel command
/// history is recorded.
struct Devices {
    laser_port: u16,
    arm_port: u16,
    wheels: std::sync::Arc<std::sync::Mutex<Vec<WheelCommand>>>,
    _rt: tokio::runtime::Runtime,
}

fn devices() -> Devices {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let wheels = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let (laser_port, arm_port) = rt.block_on(async {
        let laser = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let arm = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let ports = (
            laser.local_addr().unwrap().port(),
            arm.local_addr().unwrap().port(),
        );
        // Free space all round, 3.5 m.
        tokio::spawn(tim::listen_tcp(
            laser,
            vec![3500; 271],
            tim::Rate::Hz(15.0),
            tim::EmulatorOptions::default(),
        ));
        let w = wheels.clone();
        tokio::spawn(async move {
            loop {
                let Ok((sock, _)) = arm.accept().await else {
                    return;
                };
                let inputs = BoardInputs {
                    compass_deg: Some(0.0),
                    ..BoardInputs::default()
                };
                let (_inputs_tx, inputs_rx) = watch::channel(inputs);
                let (nmea_tx, nmea_rx) = mpsc::channel(16);
                let (wheels_tx, mut wheels_rx) = watch::channel(WheelCommand::default());
                // A receiver at the datum, 5 Hz, 9 satellites, HDOP 0.9.
                tokio::spawn(async move {
                    let datum = Datum::new(51.0, 7.0);
                    let mut tick = tokio::time::interval(Duration::from_millis(200));
                    for k in 0.. {
                        tick.tick().await;
                        let e = scout_sim::gps::Epoch {
                            t: f64::from(k) * 0.2,
                            pos: Some(Vec2::default()),
                            satellites: 9,
                            hdop: 0.9,
                            speed: 0.0,
                            course_deg: 0.0,
                            magnetic_variation_deg: None,
                        };
                        if nmea_tx
                            .send(scout_sim::gps::nmea(&e, &datum).into_bytes())
                            .await
                            .is_err()
                        {
                            break;
                        }
                    }
                });
                let w = w.clone();
                tokio::spawn(async move {
                    while wheels_rx.changed().await.is_ok() {
                        w.lock().unwrap().push(*wheels_rx.borrow_and_update());
                    }
                });
                let _ = board::serve(
                    Box::new(sock),
                    inputs_rx,
                    nmea_rx,
                    wheels_tx,
                    board::EmulatorOptions::default(),
                )
                .await;
                drop(_inputs_tx);
            }
        });
        ports
    });
    Devices {
        laser_port,
        arm_port,
        wheels,
        _rt: rt,
    }
}

fn scout_run(d: &Devices, extra: &[&str]) -> (Child, mpsc::UnboundedReceiver<String>) {
    let mut args = vec![
        "--set".to_owned(),
        "laser.transport=tcp".to_owned(),
        "--set".to_owned(),
        format!("laser.tcp_addr=\"127.0.0.1:{}\"", d.laser_port),
        "--set".to_owned(),
        "arm.transport=tcp".to_owned(),
        "--set".to_owned(),
        format!("arm.tcp_addr=\"127.0.0.1:{}\"", d.arm_port),
        "run".to_owned(),
        "--headless".to_owned(),
    ];
    args.extend(extra.iter().map(|s| (*s).to_owned()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_scout"))
        .args(&args)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::unbounded_channel();
    let out = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for l in BufReader::new(out).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    (child, rx)
}

fn wait_for(
    rx: &mut mpsc::UnboundedReceiver<String>,
    what: &str,
    within: Duration,
    seen: &mut Vec<String>,
) -> bool {
    let end = Instant::now() + within;
    while Instant::now() < end {
        while let Ok(l) = rx.try_recv() {
            let hit = l.contains(what);
            seen.push(l);
            if hit {
                return true;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

fn sigterm(child: &mut Child) -> Duration {
    let t0 = Instant::now();
    assert!(
        Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    loop {
        if child.try_wait().unwrap().is_some() {
            return t0.elapsed();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(3),
            "still running 3 s after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn scout_run_holds_without_a_goal_and_stops_the_board_on_sigterm() {
    let d = devices();
    let (mut child, mut rx) = scout_run(&d, &[]);
    let mut seen = Vec::new();
    assert!(
        wait_for(&mut rx, "[ok]   gps", Duration::from_secs(15), &mut seen),
        "{seen:#?}"
    );
    for check in [
        "[ok]   scanner",
        "[ok]   board",
        "[ok]   compass",
        "[wait] goal",
    ] {
        assert!(
            seen.iter().any(|l| l.contains(check)),
            "no {check:?} in {seen:#?}"
        );
    }
    std::thread::sleep(Duration::from_secs(1));
    let driven = d.wheels.lock().unwrap().iter().any(|w| !w.is_stopped());
    assert!(!driven, "drove without a goal");
    let took = sigterm(&mut child);
    assert!(took <= Duration::from_millis(1500), "took {took:?}");
    std::thread::sleep(Duration::from_millis(100));
    let last = *d
        .wheels
        .lock()
        .unwrap()
        .last()
        .expect("the board saw no command");
    assert_eq!(last.cause, WheelCause::Stop, "{last:?}");
}

#[test]
fn scout_run_drives_once_the_checks_pass_and_a_goal_is_set() {
    let d = devices();
    let (mut child, mut rx) = scout_run(&d, &["--goal", "51.0003,7.0"]);
    let mut seen = Vec::new();
    assert!(
        wait_for(
            &mut rx,
            "pre-flight passed",
            Duration::from_secs(15),
            &mut seen
        ),
        "{seen:#?}"
    );
    let end = Instant::now() + Duration::from_secs(3);
    while Instant::now() < end && !d.wheels.lock().unwrap().iter().any(|w| !w.is_stopped()) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let forward = d
        .wheels
        .lock()
        .unwrap()
        .iter()
        .any(|w| w.left.0 > 0.0 && w.right.0 > 0.0);
    assert!(
        forward,
        "never drove forward: {:?}",
        d.wheels.lock().unwrap()
    );
    let took = sigterm(&mut child);
    assert!(took <= Duration::from_millis(1500), "took {took:?}");
    std::thread::sleep(Duration::from_millis(100));
    let last = *d.wheels.lock().unwrap().last().unwrap();
    assert!(
        last.is_stopped() && last.cause == WheelCause::Stop,
        "{last:?}"
    );
}

#[test]
fn scout_run_keeps_retrying_a_missing_scanner_and_says_so() {
    let d = devices();
    // A port nobody listens on.
    let closed = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let d = Devices {
        laser_port: closed,
        ..d
    };
    let (mut child, mut rx) = scout_run(&d, &["--goal", "51.0003,7.0"]);
    let mut seen = Vec::new();
    assert!(
        wait_for(&mut rx, "[ok]   board", Duration::from_secs(15), &mut seen),
        "{seen:#?}"
    );
    let waiting = seen
        .iter()
        .rev()
        .find(|l| l.contains("scanner"))
        .cloned()
        .unwrap_or_default();
    assert!(
        waiting.contains("[wait]") && waiting.contains(&format!("127.0.0.1:{closed}")),
        "{waiting}"
    );
    // Still running (retrying), and it printed the checks again.
    std::thread::sleep(Duration::from_secs(6));
    assert!(child.try_wait().unwrap().is_none(), "gave up");
    seen.extend(std::iter::from_fn(|| rx.try_recv().ok()));
    assert!(
        seen.iter().filter(|l| l.contains("[wait] scanner")).count() >= 2,
        "{seen:#?}"
    );
    assert!(
        !d.wheels.lock().unwrap().iter().any(|w| !w.is_stopped()),
        "drove without a scanner"
    );
    sigterm(&mut child);
}
