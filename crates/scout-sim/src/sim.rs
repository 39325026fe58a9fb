//! The simulation actor: moves the robot through the world on (virtual) tokio time and plays
//! the devices to the stack through the real emulators.
//!
//! Each tick it reads the wheel command the emulated board has in force, advances the
//! kinematics on the ground under the robot (its slip), checks collision, clearance, goal and
//! timeout, and publishes a [`SimStatus`].
//! At 15 Hz it ray-casts a TiM310 scan and hands it to `scout_laser::emulator::serve`, which
//! writes the telegram at that moment; at 20 Hz it updates the board's sensor values; at
//! `sim.gps_rate_hz` it writes NMEA through the board. Faults cut or corrupt the transports
//! or bend the measurements while they are in force. Each GPS epoch's reported position is
//! compared with the truth ([`SimHandle::raw_fix_error`]).
//!
//! All decisions are in the pure modules; this task only moves values between them.

use crate::devices::Devices;
use crate::errors::{ErrorStats, ErrorSummary};
use crate::fault::{Fault, FaultKind};
use crate::geom::{Footprint, Pose, Vec2};
use crate::gps::{GpsModel, Truth};
use crate::kinematics::{Limits, SkidSteer};
use crate::record::Decimated;
use crate::slip::{Factors, GroundKind, Platform, SlipModel};
use crate::world::World;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scout_arm::emulator::{self as board, BoardInputs, LinkFault, WheelCause, WheelCommand};
use scout_laser::emulator as tim;
use scout_types::config::Config;
use scout_types::io::{BoxDuplex, ChannelConnector};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;
use tokio::time::{Instant, MissedTickBehavior};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// Physics step, s.
const DT: f64 = 0.01;
/// Poses kept of the path: 54 minutes at one per 0.1 s, then thinned evenly over the whole
/// run (768 kB), so that a run of any length has a path of bounded size.
pub const PATH_CAP: usize = 1 << 15;
/// Clearance is measured up to this distance, m (the laser's range).
pub const CLEARANCE_CAP_M: f64 = 4.0;
/// Held wheels this soon after the last held step continue the same stall, s.
pub const STALL_GAP_S: f64 = 1.0;
/// The BARN rule: the clock starts once the robot has moved this far, m.
const MOTION_START_M: f64 = 0.1;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Reached,
    Collision,
    Timeout,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Reached => "reached",
            Self::Collision => "collision",
            Self::Timeout => "timeout",
        }
    }
}

/// The state of the simulated world, published every physics step.
#[derive(Debug, Clone, PartialEq)]
pub struct SimStatus {
    /// Seconds since the simulation started (virtual time).
    pub time_s: f64,
    /// When the robot had first moved 0.1 m from the start (the BARN clock), s.
    pub motion_start_s: Option<f64>,
    /// The true pose.
    pub pose: Pose,
    /// True forward speed over the ground, m/s, and turn rate, rad/s (CCW positive).
    pub speed: f64,
    pub turn_rate: f64,
    /// The slip of the latest step: true motion over the wheels' motion.
    pub slip: Factors,
    /// The kind of ground region under the robot (`None`: the ground of `[sim]`).
    pub ground: Option<GroundKind>,
    pub distance_to_goal: f64,
    /// Length of the path driven, m.
    pub path_m: f64,
    /// Smallest clearance between the footprint and any obstacle so far, m (capped at 4 m).
    pub min_clearance_m: f64,
    /// Present clearance, m.
    pub clearance_m: f64,
    /// The wheel command the emulated board has in force.
    pub wheels: WheelCommand,
    /// Stop commands the emulated board has obeyed (from any connection).
    pub board_stops: u64,
    pub laser_plugged: bool,
    pub link_up: bool,
    /// Names of the faults in force.
    pub faults: Vec<&'static str>,
    /// The wheels are held this step (a `stall` fault, or a step onto a `[[stump]]` refused).
    pub held: bool,
    /// Stalls so far: episodes of held wheels under a commanded motion (a hold that resumes
    /// within [`STALL_GAP_S`] of the last is the same episode).
    pub stalls: u32,
    /// When the latest stall began, s.
    pub stall_started_s: Option<f64>,
    pub outcome: Option<Outcome>,
}

/// The devices' connectors, to pass to the stack in place of USB and serial.
#[derive(Debug)]
pub struct SimDevices {
    pub laser: ChannelConnector,
    pub arm: ChannelConnector,
}

/// The running simulation.
#[derive(Debug, Clone)]
pub struct SimHandle {
    status: watch::Receiver<SimStatus>,
    path: Arc<Mutex<Decimated<Pose>>>,
    fix_errors: Arc<Mutex<ErrorStats>>,
    token: CancellationToken,
}

impl SimHandle {
    /// The status channel (latest value).
    pub fn status(&self) -> watch::Receiver<SimStatus> {
        self.status.clone()
    }

    /// The path driven so far, sampled every 0.1 s (for the first hour; a longer run keeps
    /// [`PATH_CAP`] poses evenly spaced over the whole run).
    pub fn path(&self) -> Vec<Pose> {
        self.path
            .lock()
            .map(|p| p.as_slice().to_vec())
            .unwrap_or_default()
    }

    /// The GPS receiver's own error so far: the distance of each reported position (with
    /// any injected jump) from the true one, m; `None` before the first fix.
    pub fn raw_fix_error(&self) -> Option<ErrorSummary> {
        self.fix_errors.lock().ok().and_then(|e| e.summary())
    }

    /// Waits until the run has an outcome (or the simulation ended) and returns that status.
    pub async fn finished(&self) -> SimStatus {
        let mut rx = self.status.clone();
        let r = rx
            .wait_for(|s| s.outcome.is_some())
            .await
            .map(|s| s.clone());
        r.unwrap_or_else(|_| self.status.borrow().clone())
    }

    /// Stops the simulation (the emulated devices go away).
    pub fn shutdown(&self) {
        self.token.cancel();
    }
}

/// Namespace of [`Simulation::spawn`].
#[derive(Debug)]
pub struct Simulation;

impl Simulation {
    /// Starts simulating `world` for the robot and models of `config`, deterministic for
    /// `seed`, with `faults`. Runs until an outcome (reached, collision, `sim.timeout_s`) or
    /// until `token` is cancelled; the emulated devices stay connected after an outcome (the
    /// robot no longer moves) so that the stack can be shut down cleanly.
    pub fn spawn(
        tracker: &TaskTracker,
        token: CancellationToken,
        world: World,
        config: &Config,
        seed: u64,
        faults: Vec<Fault>,
    ) -> (SimHandle, SimDevices) {
        Self::spawn_recording(tracker, token, world, config, seed, faults, PATH_CAP)
    }

    /// [`Simulation::spawn`], keeping at most `path_cap` poses of the path (tests of the
    /// thinning use a small one).
    pub fn spawn_recording(
        tracker: &TaskTracker,
        token: CancellationToken,
        world: World,
        config: &Config,
        seed: u64,
        faults: Vec<Fault>,
        path_cap: usize,
    ) -> (SimHandle, SimDevices) {
        let (laser, laser_plug) = ChannelConnector::new("sim-tim310");
        let (arm, arm_plug) = ChannelConnector::new("sim-arm-board");
        let fp = Footprint::from_config(&config.robot);
        let start = world.start;
        let status0 = SimStatus {
            time_s: 0.0,
            motion_start_s: None,
            pose: start,
            speed: 0.0,
            turn_rate: 0.0,
            slip: Factors::NONE,
            ground: world.ground_at(start.pos()).map(|g| g.kind),
            distance_to_goal: start.pos().dist(world.goal),
            path_m: 0.0,
            min_clearance_m: world.clearance(&fp.at(&start), CLEARANCE_CAP_M),
            clearance_m: world.clearance(&fp.at(&start), CLEARANCE_CAP_M),
            wheels: WheelCommand::default(),
            board_stops: 0,
            laser_plugged: false,
            link_up: false,
            faults: Vec::new(),
            held: false,
            stalls: 0,
            stall_started_s: None,
            outcome: None,
        };
        let (status_tx, status_rx) = watch::channel(status0.clone());
        let mut record = Decimated::new(path_cap);
        record.push(start);
        let path = Arc::new(Mutex::new(record));
        let fix_errors = Arc::new(Mutex::new(ErrorStats::default()));
        let runner = Runner {
            tracker: tracker.clone(),
            token: token.clone(),
            devices: Devices::new(config),
            gps: GpsModel::new(&config.sim),
            platform: Platform {
                kin: SkidSteer::new(Limits::from_config(&config.robot)),
                slip: SlipModel::new(&config.sim),
            },
            fp,
            timeout_s: config.sim.timeout_s,
            stall_current_a: config.sim.stall_current_a,
            last_held_s: None,
            gps_period: 1.0 / config.sim.gps_rate_hz.max(0.1),
            rng: Rngs::new(seed),
            faults,
            world,
            status: status0,
            status_tx,
            path: path.clone(),
            fix_errors: fix_errors.clone(),
            laser_plug,
            arm_plug,
            laser: None,
            arm: None,
            board_inputs: watch::channel(BoardInputs::default()).0,
            emulator_seed: seed,
            garbage_count: 0,
        };
        tracker.spawn(runner.run());
        (
            SimHandle {
                status: status_rx,
                path,
                fix_errors,
                token,
            },
            SimDevices { laser, arm },
        )
    }
}

/// Independent random streams per device, so that one model's draws never shift another's.
#[derive(Debug)]
struct Rngs {
    laser: ChaCha8Rng,
    compass: ChaCha8Rng,
    ultrasonic: ChaCha8Rng,
    power: ChaCha8Rng,
    gps: ChaCha8Rng,
    slip: ChaCha8Rng,
}

impl Rngs {
    fn new(seed: u64) -> Self {
        let r = |k: u64| ChaCha8Rng::seed_from_u64(seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        Self {
            laser: r(1),
            compass: r(2),
            ultrasonic: r(3),
            power: r(4),
            gps: r(5),
            slip: r(6),
        }
    }
}

/// One plugged-in laser connection.
#[derive(Debug)]
struct LaserConn {
    scans: mpsc::Sender<tim::EmulatedScan>,
    token: CancellationToken,
}

/// One plugged-in board connection.
#[derive(Debug)]
struct ArmConn {
    nmea: mpsc::Sender<Vec<u8>>,
    wheels: watch::Receiver<WheelCommand>,
    task: JoinHandle<()>,
    last_cause: WheelCause,
}

#[derive(Debug)]
struct Runner {
    tracker: TaskTracker,
    token: CancellationToken,
    devices: Devices,
    gps: GpsModel,
    platform: Platform,
    fp: Footprint,
    timeout_s: f64,
    stall_current_a: f64,
    /// The last step the wheels were held under a command, s.
    last_held_s: Option<f64>,
    gps_period: f64,
    rng: Rngs,
    faults: Vec<Fault>,
    world: World,
    status: SimStatus,
    status_tx: watch::Sender<SimStatus>,
    path: Arc<Mutex<Decimated<Pose>>>,
    fix_errors: Arc<Mutex<ErrorStats>>,
    laser_plug: mpsc::Sender<BoxDuplex>,
    arm_plug: mpsc::Sender<BoxDuplex>,
    laser: Option<LaserConn>,
    arm: Option<ArmConn>,
    board_inputs: watch::Sender<BoardInputs>,
    emulator_seed: u64,
    garbage_count: u64,
}

/// Line noise: bytes that look almost like CoLa (STX, ETX, magic bytes) but are not.
fn garbage_bytes(k: u64) -> Vec<u8> {
    let mut x = k.wrapping_mul(0x2545_F491_4F6C_DD1D) | 1;
    (0..48)
        .map(|i| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            match i % 11 {
                0 => 0x02,
                5 => 0x03,
                _ => (x & 0xFF) as u8,
            }
        })
        .collect()
}

/// Buffer of the in-memory pipes: a few telegrams.
const PIPE_BYTES: usize = 64 * 1024;

impl Runner {
    fn active(&self, t: f64, f: impl Fn(&FaultKind) -> bool) -> Option<Fault> {
        self.faults
            .iter()
            .copied()
            .find(|x| f(&x.kind) && x.active(t))
    }

    async fn run(mut self) {
        let t0 = Instant::now();
        let every = |s: f64| {
            let mut i = tokio::time::interval_at(t0, Duration::from_secs_f64(s));
            i.set_missed_tick_behavior(MissedTickBehavior::Burst);
            i
        };
        let mut physics = every(DT);
        let mut scans = every(1.0 / 15.0);
        let mut inputs = every(0.05);
        let mut gps = every(self.gps_period);
        self.manage_connections(0.0);
        loop {
            tokio::select! {
                biased;
                _ = self.token.cancelled() => break,
                _ = physics.tick() => {
                    let t = t0.elapsed().as_secs_f64();
                    self.manage_connections(t);
                    self.physics(t);
                }
                _ = scans.tick() => self.scan(t0.elapsed().as_secs_f64()),
                _ = inputs.tick() => self.board(t0.elapsed().as_secs_f64()),
                _ = gps.tick() => self.gps(t0.elapsed().as_secs_f64()),
            }
        }
        if let Some(l) = self.laser.take() {
            l.token.cancel();
        }
    }

    /// Plugs and unplugs the transports as the faults say.
    fn manage_connections(&mut self, t: f64) {
        let unplugged = self
            .active(t, |k| matches!(k, FaultKind::LaserUnplug))
            .is_some();
        if unplugged {
            if let Some(l) = self.laser.take() {
                tracing::info!(t, "sim: laser unplugged");
                l.token.cancel();
            }
        } else if self.laser.is_none() {
            let (ours, theirs) = tokio::io::duplex(PIPE_BYTES);
            if self.laser_plug.try_send(Box::new(theirs)).is_ok() {
                let (tx, rx) = mpsc::channel(4);
                let token = self.token.child_token();
                let t2 = token.clone();
                self.tracker.spawn(async move {
                    tokio::select! {
                        biased;
                        _ = t2.cancelled() => {}
                        r = tim::serve(Box::new(ours), rx, tim::EmulatorOptions::default()) => {
                            if let Err(e) = r {
                                tracing::debug!("sim: laser emulator ended: {e}");
                            }
                        }
                    }
                });
                self.laser = Some(LaserConn { scans: tx, token });
                if t > 0.0 {
                    tracing::info!(t, "sim: laser plugged in");
                }
            }
        }
        let dropped = self
            .active(t, |k| matches!(k, FaultKind::LinkDrop))
            .is_some();
        // Only on a change: every send wakes the emulated board.
        self.board_inputs.send_if_modified(|i| {
            let f = dropped.then_some(LinkFault::DropLink);
            let changed = i.fault != f;
            i.fault = f;
            changed
        });
        if let Some(a) = &mut self.arm {
            let w = *a.wheels.borrow();
            if w.cause == WheelCause::Stop && a.last_cause != WheelCause::Stop {
                self.status.board_stops += 1;
                tracing::info!(t, "sim: the board received a stop command");
            }
            a.last_cause = w.cause;
            if a.task.is_finished() && !dropped {
                self.arm = None;
            }
        }
        if self.arm.is_none() && !dropped {
            let (ours, theirs) = tokio::io::duplex(PIPE_BYTES);
            if self.arm_plug.try_send(Box::new(theirs)).is_ok() {
                let (nmea_tx, nmea_rx) = mpsc::channel(64);
                let (wheels_tx, wheels_rx) = watch::channel(WheelCommand::default());
                let opts = board::EmulatorOptions {
                    seed: self.emulator_seed,
                    ..board::EmulatorOptions::default()
                };
                let inputs = self.board_inputs.subscribe();
                let task = self.tracker.spawn(async move {
                    if let Err(e) =
                        board::serve(Box::new(ours), inputs, nmea_rx, wheels_tx, opts).await
                    {
                        tracing::debug!("sim: board emulator ended: {e}");
                    }
                });
                self.arm = Some(ArmConn {
                    nmea: nmea_tx,
                    wheels: wheels_rx,
                    task,
                    last_cause: WheelCause::Idle,
                });
            }
        }
    }

    fn wheels(&self) -> WheelCommand {
        self.arm
            .as_ref()
            .map(|a| *a.wheels.borrow())
            .unwrap_or_default()
    }

    fn physics(&mut self, t: f64) {
        let wheels = self.wheels();
        let s = &mut self.status;
        s.time_s = t;
        s.wheels = wheels;
        s.laser_plugged = self.laser.is_some();
        s.link_up = self.arm.as_ref().is_some_and(|a| !a.task.is_finished());
        s.faults = self
            .faults
            .iter()
            .filter(|f| f.active(t))
            .map(|f| f.kind.name())
            .collect();
        if s.outcome.is_some() {
            self.platform.kin.halt();
            s.speed = 0.0;
            s.turn_rate = 0.0;
            let _ = self.status_tx.send_replace(s.clone());
            return;
        }
        let v0 = self.platform.kin.v;
        let before = s.pose;
        let step = self.platform.step(
            &self.world,
            before,
            (wheels.left.0, wheels.right.0),
            DT,
            &mut self.rng.slip,
        );
        let commanded = !wheels.is_stopped();
        // A stall: the wheels are held by the fault, or because the step would run the
        // footprint onto a stump (the pose before it never touches one, so backing away is
        // always free). The robot stays where it was and the motors wind up.
        let held = self
            .faults
            .iter()
            .any(|f| f.kind == FaultKind::Stall && f.active(t))
            || self.world.stump_under(&self.fp.at(&step.pose)).is_some();
        let (pose, speed, turn_rate) = if held {
            self.platform.kin.halt();
            self.devices
                .power
                .step_held(commanded, self.stall_current_a, DT, &mut self.rng.power);
            (before, 0.0, 0.0)
        } else {
            let kin = &self.platform.kin;
            let accel = (kin.v - v0) / DT;
            // The motors work for the wheels' motion, whatever the ground makes of it.
            self.devices
                .power
                .step(kin.v, kin.w, accel, DT, &mut self.rng.power);
            (step.pose, step.speed, step.turn_rate)
        };
        s.held = held;
        if held && commanded {
            if self.last_held_s.is_none_or(|l| t - l > STALL_GAP_S) {
                s.stalls += 1;
                s.stall_started_s = Some(t);
                tracing::info!(t, x = pose.x, y = pose.y, "sim: wheels held (stall)");
            }
            self.last_held_s = Some(t);
        }
        s.pose = pose;
        s.speed = speed;
        s.turn_rate = turn_rate;
        s.slip = step.slip;
        s.ground = step.ground;
        s.path_m += before.pos().dist(pose.pos());
        if s.motion_start_s.is_none() && pose.pos().dist(self.world.start.pos()) > MOTION_START_M {
            s.motion_start_s = Some(t);
        }
        let obb = self.fp.at(&pose);
        s.clearance_m = self.world.clearance(&obb, CLEARANCE_CAP_M);
        s.min_clearance_m = s.min_clearance_m.min(s.clearance_m);
        s.distance_to_goal = pose.pos().dist(self.world.goal);
        if self.world.collides(&obb) {
            s.outcome = Some(Outcome::Collision);
            self.platform.kin.halt();
            tracing::info!(t, x = pose.x, y = pose.y, "sim: collision");
        } else if s.distance_to_goal <= self.world.goal_radius {
            s.outcome = Some(Outcome::Reached);
        } else if t >= self.timeout_s {
            s.outcome = Some(Outcome::Timeout);
        }
        // A sample every 0.1 s for the path picture and the determinism test.
        let k = (t / DT).round() as u64;
        if (k.is_multiple_of(10) || s.outcome.is_some())
            && let Ok(mut p) = self.path.lock()
            && !p.push(pose)
            && s.outcome.is_some()
        {
            // The last pose is kept whatever the thinning.
            p.set_last(pose);
        }
        let _ = self.status_tx.send_replace(s.clone());
    }

    fn scan(&mut self, t: f64) {
        let Some(l) = &self.laser else { return };
        let mm = self
            .devices
            .laser
            .scan_mm(&self.world, &self.status.pose, &mut self.rng.laser);
        let mut scan = tim::EmulatedScan::tim310(mm);
        if self
            .active(t, |k| matches!(k, FaultKind::LaserGarbage))
            .is_some()
        {
            // Damaged telegrams, and now and then line noise between them.
            self.garbage_count += 1;
            scan = scan.with_fault(if self.garbage_count.is_multiple_of(4) {
                tim::ScanFault::Garbage(garbage_bytes(self.garbage_count))
            } else {
                tim::ScanFault::Corrupt
            });
        }
        // A full queue means the host is not reading: the device drops the scan, as a TiM does.
        let _ = l.scans.try_send(scan);
    }

    fn board(&mut self, t: f64) {
        let bias = match self.active(t, |k| matches!(k, FaultKind::CompassBias { .. })) {
            Some(Fault {
                kind: FaultKind::CompassBias { degrees },
                ..
            }) => degrees,
            _ => 0.0,
        };
        let pose = self.status.pose;
        let d = &self.devices;
        let compass = d
            .compass
            .heading_deg(&pose, d.power.motors_a, bias, &mut self.rng.compass);
        let us = d
            .ultrasonic
            .ranges_mm(&self.world, &pose, &mut self.rng.ultrasonic);
        let (electronics, motors, battery) =
            (d.power.electronics_a, d.power.motors_a, d.power.battery_v());
        self.board_inputs.send_modify(|i| {
            i.compass_deg = Some(compass);
            i.ultrasonic_m = us.map(|r| r.map(|mm| f64::from(mm) / 1000.0));
            i.electronics_a = electronics;
            i.motors_a = motors;
            i.battery_v = battery;
        });
    }

    fn gps(&mut self, t: f64) {
        let Some(a) = &self.arm else { return };
        let offset = match self.active(t, |k| matches!(k, FaultKind::GpsJump { .. })) {
            Some(Fault {
                kind: FaultKind::GpsJump { metres },
                ..
            }) => Vec2::new(metres, 0.0),
            _ => Vec2::default(),
        };
        let truth = Truth {
            pos: self.status.pose.pos(),
            speed: self.status.speed.abs(),
            course_deg: self.status.pose.heading_deg(),
            outage: self
                .active(t, |k| matches!(k, FaultKind::GpsOutage))
                .is_some(),
            offset,
        };
        let epoch = self.gps.epoch(t, &truth, &mut self.rng.gps);
        if let (Some(p), Ok(mut e)) = (epoch.pos, self.fix_errors.lock()) {
            e.push(p.dist(truth.pos));
        }
        let text = crate::gps::nmea(&epoch, &self.world.datum);
        let _ = a.nmea.try_send(text.into_bytes());
    }
}
