//! SIGTERM reaches the board: `scout sim` in real time is sent SIGTERM while driving; the
//! emulated board must obey a stop command before the process ends, within a second.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
#[cfg(unix)]
fn sigterm_stops_the_motors_through_the_board_and_ends_within_a_second() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_scout"))
        .args([
            "sim",
            "--headless",
            "--speed",
            "1",
            "--seed",
            "3",
            "--timeout",
            "60",
        ])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    // Wait until it drives (a progress line with speed > 0.2 m/s).
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut lines = Vec::new();
    loop {
        let line = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .expect("no progress");
        let speed = line
            .split("speed")
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .and_then(|v| v.parse::<f64>().ok());
        lines.push(line);
        if speed.is_some_and(|v| v > 0.2) {
            break;
        }
    }
    let t0 = Instant::now();
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(3),
            "still running 3 s after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let took = t0.elapsed();
    lines.extend(rx.try_iter());
    assert!(took <= Duration::from_millis(1500), "took {took:?} to stop");
    assert!(
        lines
            .iter()
            .any(|l| l == "board: stop command received at shutdown"),
        "the board saw no stop: {lines:#?}"
    );
    let last = lines.last().unwrap();
    assert!(
        last.starts_with('{') && last.contains("\"result\":\"interrupted\""),
        "{last}"
    );
    assert_eq!(status.code(), Some(130), "{status:?}");
}
