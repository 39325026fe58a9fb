//! `scout arm probe`: handshake with the ARM board, then print what it sends until
//! interrupted. Never drives the motors (it sends heartbeats only). The logic is
//! `scout_arm::probe`; this module only parses arguments and prints.

use anyhow::Context as _;
use scout_arm::{LinkEvent, SerialConnector};
use scout_types::config::{ArmTransport, Config};
use scout_types::io::{Connector, TcpConnector};
use std::io::Write as _;
use std::process::ExitCode;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

#[derive(Debug, clap::Subcommand)]
pub enum ArmCmd {
    /// Handshake with the board, then print its sensor frames (and faults) until Ctrl-C.
    ///
    /// Without --serial or --tcp the board is reached as `[arm]` in the config says.
    /// Exit codes: 0 after Ctrl-C or --count frames; 1 when the board cannot be reached, is
    /// refused (incompatible protocol) or goes silent.
    Probe(ProbeArgs),
}

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("transport").args(["serial", "tcp"])))]
pub struct ProbeArgs {
    /// Serial port of the board, optionally with the baud rate: /dev/ttyUSB0@115200
    #[arg(long, value_name = "PATH[@BAUD]")]
    pub serial: Option<String>,
    /// TCP address of the board (the board is the server): 192.168.0.2:5000
    #[arg(long, value_name = "HOST:PORT")]
    pub tcp: Option<String>,
    /// Connect and handshake timeout, seconds [default: arm.connect_timeout_s]
    #[arg(long, value_name = "SECS")]
    pub timeout: Option<f64>,
    /// Stop after this many sensor frames
    #[arg(long, value_name = "N")]
    pub count: Option<u64>,
    /// Print NMEA bytes passed through by the board too
    #[arg(long)]
    pub nmea: bool,
    /// One JSON object per line instead of text
    #[arg(long)]
    pub json: bool,
}

pub async fn run(
    cmd: ArmCmd,
    config: Config,
    token: CancellationToken,
) -> anyhow::Result<ExitCode> {
    match cmd {
        ArmCmd::Probe(args) => probe(args, &config, token).await,
    }
}

async fn probe(
    args: ProbeArgs,
    config: &Config,
    token: CancellationToken,
) -> anyhow::Result<ExitCode> {
    let timeout = Duration::from_secs_f64(
        args.timeout
            .unwrap_or(config.arm.connect_timeout_s)
            .clamp(0.01, 3600.0),
    );
    let arm = &config.arm;
    match (&args.serial, &args.tcp) {
        (Some(spec), _) => {
            let c = SerialConnector::parse(spec, arm.serial_baud)?;
            probe_with(&c, timeout, &args, token).await
        }
        (None, Some(addr)) => {
            let c = TcpConnector {
                addr: addr.clone(),
                timeout,
            };
            probe_with(&c, timeout, &args, token).await
        }
        (None, None) => match arm.transport {
            ArmTransport::Serial => {
                let c = SerialConnector {
                    path: arm.serial_path.clone(),
                    baud: arm.serial_baud,
                };
                probe_with(&c, timeout, &args, token).await
            }
            ArmTransport::Tcp => {
                let c = TcpConnector {
                    addr: arm.tcp_addr.clone(),
                    timeout,
                };
                probe_with(&c, timeout, &args, token).await
            }
        },
    }
}

async fn probe_with(
    connector: &impl Connector,
    timeout: Duration,
    args: &ProbeArgs,
    token: CancellationToken,
) -> anyhow::Result<ExitCode> {
    let target = connector.describe();
    let mut probe = tokio::select! {
        _ = token.cancelled() => return Ok(ExitCode::SUCCESS),
        // The errors name the target themselves.
        p = scout_arm::probe(connector, timeout) => p?,
    };
    let mut out = std::io::stdout().lock();
    if args.json {
        let hello = serde_json::json!({
            "board": { "firmware": probe.board.firmware.to_string(), "protocol": probe.board.protocol },
            "target": target,
        });
        writeln!(out, "{hello}")?;
    } else {
        writeln!(out, "{} on {target}", probe.board)?;
    }
    out.flush()?;
    drop(out);
    let mut frames = 0u64;
    let result = loop {
        if args.count.is_some_and(|n| frames >= n) {
            break Ok(());
        }
        let ev = tokio::select! {
            _ = token.cancelled() => break Ok(()),
            ev = probe.next_event() => ev,
        };
        match ev {
            Ok(ev) => {
                if matches!(ev, LinkEvent::Sensors(_)) {
                    frames += 1;
                }
                print_event(&ev, args)?;
            }
            Err(e) => break Err(e),
        }
    };
    let h = probe.health.clone();
    probe.close().await;
    let last =
        |label: &str, m: Option<&str>| m.map(|m| format!("; {label}: {m}")).unwrap_or_default();
    eprintln!(
        "{frames} sensor frames; frames good {} bad {}{}{}",
        h.frames_good,
        h.frames_bad,
        last("last bad frame", h.bad_frames.last_message.as_deref()),
        last("last error", h.errors.last_message.as_deref()),
    );
    result.with_context(|| format!("link to {target}"))?;
    Ok(ExitCode::SUCCESS)
}

fn print_event(ev: &LinkEvent, args: &ProbeArgs) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match ev {
        LinkEvent::Sensors(s) if args.json => writeln!(out, "{}", serde_json::to_string(s)?)?,
        LinkEvent::Sensors(s) => {
            let compass = s.heading.map_or_else(
                || "failed".to_owned(),
                |h| format!("{:6.2}°", h.magnetic_deg),
            );
            let us: Vec<String> = s
                .ultrasonic
                .ranges
                .iter()
                .map(|r| r.map_or_else(|| "  -   ".to_owned(), |m| format!("{:.3} m", m.0)))
                .collect();
            writeln!(
                out,
                "seq {:>8}  t {:>10.3} s  compass {compass}  ultrasonic {}  electronics {:.3} A  motors {:.3} A  battery {:.2} V",
                s.seq,
                f64::from(s.board_time_ms) / 1000.0,
                us.join(" | "),
                s.currents.electronics.0,
                s.currents.motors.0,
                s.battery.0,
            )?;
        }
        LinkEvent::Nmea(bytes) if args.nmea => {
            let text = String::from_utf8_lossy(bytes);
            if args.json {
                writeln!(out, "{}", serde_json::json!({ "nmea": text }))?;
            } else {
                write!(out, "{text}")?;
            }
        }
        LinkEvent::Nmea(_) => {}
        LinkEvent::Fault(f) if args.json => {
            writeln!(out, "{}", serde_json::json!({ "fault": format!("{f:?}") }))?;
        }
        LinkEvent::Fault(f) => writeln!(out, "fault: {f:?}")?,
        LinkEvent::Hello(_) => {}
        LinkEvent::Incompatible(id) => writeln!(out, "board now reports {id}")?, // probe fails next
    }
    out.flush()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use scout_arm::emulator::{BoardInputs, EmulatorOptions, WheelCommand, serve};
    use scout_types::io::ChannelConnector;
    use tokio::sync::{mpsc, watch};

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(subcommand)]
        cmd: ArmCmd,
    }

    #[test]
    fn serial_and_tcp_exclude_each_other() {
        let ArmCmd::Probe(a) =
            Cli::try_parse_from(["arm", "probe", "--serial", "/dev/ttyUSB0@57600"])
                .unwrap()
                .cmd;
        assert_eq!(a.serial.as_deref(), Some("/dev/ttyUSB0@57600"));
        assert!(
            Cli::try_parse_from(["arm", "probe", "--serial", "/dev/x", "--tcp", "h:1"]).is_err()
        );
        assert!(
            Cli::try_parse_from(["arm", "probe"]).is_ok(),
            "falls back to [arm]"
        );
    }

    #[tokio::test(start_paused = true)]
    async fn probe_prints_frames_from_an_emulated_board() {
        let (connector, plug) = ChannelConnector::new("emulated");
        let (host, board) = tokio::io::duplex(4096);
        plug.send(Box::new(host)).await.unwrap();
        let (_inputs_tx, inputs) = watch::channel(BoardInputs::default());
        let (_nmea_tx, nmea) = mpsc::channel(1);
        let (wheels_tx, _wheels) = watch::channel(WheelCommand::default());
        tokio::spawn(serve(
            Box::new(board),
            inputs,
            nmea,
            wheels_tx,
            EmulatorOptions::default(),
        ));
        let args = ProbeArgs {
            serial: None,
            tcp: None,
            timeout: None,
            count: Some(3),
            nmea: false,
            json: true,
        };
        let code = probe_with(
            &connector,
            Duration::from_secs(2),
            &args,
            CancellationToken::new(),
        )
        .await
        .unwrap();
        assert_eq!(code, ExitCode::SUCCESS);
    }

    #[tokio::test(start_paused = true)]
    async fn probe_fails_clearly_when_nothing_answers() {
        let (connector, _plug) = ChannelConnector::new("nobody");
        let args = ProbeArgs {
            serial: None,
            tcp: None,
            timeout: None,
            count: None,
            nmea: false,
            json: false,
        };
        let e = probe_with(
            &connector,
            Duration::from_secs(2),
            &args,
            CancellationToken::new(),
        )
        .await
        .unwrap_err();
        assert!(
            format!("{e:#}").contains("did not connect within 2s"),
            "{e:#}"
        );
    }
}
