//! An emulated ARM board on a TCP port, for trying the link without hardware:
//!
//! ```text
//! cargo run -p scout-arm --example emulated_board -- 127.0.0.1:5000
//! scout arm probe --tcp 127.0.0.1:5000
//! ```
//!
//! It serves one host at a time, streams sensor frames at 20 Hz (a slowly turning compass),
//! passes a GGA sentence through once a second, obeys drive commands and its watchdog, and
//! prints the wheel command in force whenever it changes. Loopback only by default.

use scout_arm::emulator::{BoardInputs, EmulatorOptions, WheelCommand, serve_with};
use std::time::Duration;
use tokio::sync::{mpsc, watch};

#[tokio::main]
async fn main() -> std::io::Result<()> {
    let addr = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "127.0.0.1:5000".into());
    let listener = tokio::net::TcpListener::bind(&addr).await?;
    eprintln!("emulated ARM board listening on {}", listener.local_addr()?);

    let (inputs_tx, mut inputs) = watch::channel(BoardInputs {
        ultrasonic_m: [Some(1.2), None, Some(0.8)],
        ..BoardInputs::default()
    });
    let (nmea_tx, mut nmea) = mpsc::channel::<Vec<u8>>(16);
    let (wheels_tx, mut wheels) = watch::channel(WheelCommand::default());

    tokio::spawn(async move {
        let mut tick = tokio::time::interval(Duration::from_millis(100));
        let mut heading = 0.0_f64;
        loop {
            tick.tick().await;
            heading = (heading + 1.0) % 360.0;
            inputs_tx.send_modify(|i| i.compass_deg = Some(heading));
        }
    });
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(Duration::from_secs(1));
        loop {
            tick.tick().await;
            let gga = b"$GPGGA,120000.00,4807.0380,N,01131.0000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n";
            if nmea_tx.send(gga.to_vec()).await.is_err() {
                return;
            }
        }
    });
    tokio::spawn(async move {
        let mut shown: Option<(f64, f64, std::mem::Discriminant<_>)> = None;
        while wheels.changed().await.is_ok() {
            let w = *wheels.borrow_and_update();
            // Each repeated drive frame has a new sequence number; show real changes only.
            let now = (w.left.0, w.right.0, std::mem::discriminant(&w.cause));
            if shown == Some(now) {
                continue;
            }
            shown = Some(now);
            eprintln!(
                "wheels: left {:+.3} m/s right {:+.3} m/s ({:?})",
                w.left.0, w.right.0, w.cause
            );
        }
    });

    loop {
        let (stream, peer) = listener.accept().await?;
        stream.set_nodelay(true)?;
        eprintln!("host connected from {peer}");
        let r = serve_with(
            Box::new(stream),
            &mut inputs,
            &mut nmea,
            &wheels_tx,
            &EmulatorOptions::default(),
        )
        .await;
        eprintln!("host {peer} gone ({r:?})");
    }
}
