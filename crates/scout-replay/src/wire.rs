//! The journal as recorded: one JSON [`Record`] per MCAP message on [`TOPIC`].
//!
//! Times are nanoseconds from the journal's origin (the start of the stack), so a replay can
//! put them on a clock of its own and every difference between two of them is what it was.
//! A scan or a plan is written once, the first time an entry refers to it, and referred to
//! by a number after that; the [`Encoder`] keeps the last few it wrote to know.
//!
//! JSON because several of the messages are internally tagged enums, which the compact
//! binary formats cannot read back; floats round-trip exactly (serde_json's
//! `float_roundtrip`, and a test below).

use scout_types::config::Config;
use scout_types::health::LinkState;
use scout_types::journal::{Core, Entry, Numbered, PoseInput};
use scout_types::plan::{OdomPose, Plan};
use scout_types::pose::PoseEstimate;
use scout_types::{
    Avoidance, DeadReckoning, DecisionTrace, DriveCommand, EStop, GoalDirection, GpsFix, Mission,
    NmeaChunk, Scan, Sensors, Stamp,
};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::Arc;

/// The MCAP topic of the journal.
pub const TOPIC: &str = "/scout/journal";
/// Its message encoding.
pub const ENCODING: &str = "json";
/// The name of its schema; the version is in the file's `scout` metadata.
pub const SCHEMA_NAME: &str = "scout.journal.Record";
/// How many scans and plans the encoder remembers having written.
const REMEMBERED: usize = 32;

/// Nanoseconds from `origin` to `t` (negative before it).
pub fn ns(origin: Stamp, t: Stamp) -> i64 {
    if t >= origin {
        i64::try_from(t.duration_since(origin).as_nanos()).unwrap_or(i64::MAX)
    } else {
        -i64::try_from(origin.duration_since(t).as_nanos()).unwrap_or(i64::MAX)
    }
}

/// The instant `ns` nanoseconds from `base`.
pub fn at(base: Stamp, ns: i64) -> Stamp {
    let d = std::time::Duration::from_nanos(ns.unsigned_abs());
    if ns >= 0 { base + d } else { base - d }
}

/// A value and its stamp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct At<T> {
    pub t: i64,
    pub v: T,
}

/// Dead reckoning with both its stamps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Dr {
    pub t: i64,
    pub at_scan: Option<(i64, OdomPose)>,
    pub v: DeadReckoning,
}

/// One arbiter decision: what it held and what it decided.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecideRec {
    pub seq: u64,
    pub now: i64,
    pub scan: Option<u64>,
    pub avoidance: Option<At<Avoidance>>,
    pub goal: At<GoalDirection>,
    pub sensors: Option<At<Sensors>>,
    pub link: LinkState,
    pub laser: LinkState,
    pub estop: EStop,
    pub plan: Option<u64>,
    /// The GPS fix the stall detector compared the command with.
    #[serde(default)]
    pub fix: Option<At<GpsFix>>,
    pub cmd: At<DriveCommand>,
    pub trace: At<DecisionTrace>,
    pub odometry: Dr,
}

/// What the pose estimator took at one event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseInputRec {
    Drive(At<DriveCommand>),
    Sensors(At<Sensors>),
    Fix(At<GpsFix>),
    Tick,
}

/// One message of the journal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Record {
    /// A scan, numbered for the entries that refer to it.
    Scan {
        id: u64,
        t: i64,
        scan: Scan,
    },
    /// A plan, numbered likewise.
    PlanValue {
        id: u64,
        t: i64,
        plan: Plan,
    },
    Config {
        seq: u64,
        core: Core,
        config: Box<Config>,
    },
    Avoid {
        seq: u64,
        scan: u64,
        plan: Option<u64>,
        odometry: Option<Dr>,
        out: At<Avoidance>,
    },
    Plan {
        seq: u64,
        scan: u64,
        odometry: Dr,
        plan: u64,
    },
    Decide(Box<DecideRec>),
    GpsStart {
        seq: u64,
        now: i64,
    },
    GpsChunk {
        seq: u64,
        t: i64,
        hex: String,
        fixes: usize,
    },
    GpsTick {
        seq: u64,
        now: i64,
        fixes: usize,
    },
    GpsFix {
        seq: u64,
        fix: At<GpsFix>,
    },
    GpsNavigate {
        seq: u64,
        now: i64,
        sensors: Option<At<Sensors>>,
        /// The pose estimate the navigator steered on.
        #[serde(default)]
        pose: Option<At<PoseEstimate>>,
        /// Only when it differs from the one written last.
        mission: Option<Mission>,
        out: At<GoalDirection>,
    },
    /// The pose estimator took an input and gave an estimate.
    Pose {
        seq: u64,
        now: i64,
        input: PoseInputRec,
        out: Option<At<PoseEstimate>>,
    },
}

impl Record {
    /// The journal number of an entry (`None` for a scan or plan value).
    pub fn seq(&self) -> Option<u64> {
        match self {
            Self::Scan { .. } | Self::PlanValue { .. } => None,
            Self::Config { seq, .. }
            | Self::Avoid { seq, .. }
            | Self::Plan { seq, .. }
            | Self::GpsStart { seq, .. }
            | Self::GpsChunk { seq, .. }
            | Self::GpsTick { seq, .. }
            | Self::GpsFix { seq, .. }
            | Self::GpsNavigate { seq, .. }
            | Self::Pose { seq, .. } => Some(*seq),
            Self::Decide(d) => Some(d.seq),
        }
    }
}

/// Turns journal entries into records, writing each scan and plan once.
#[derive(Debug)]
pub struct Encoder {
    origin: Stamp,
    scans: VecDeque<(Arc<Scan>, u64)>,
    plans: VecDeque<(Arc<Plan>, u64)>,
    next_id: u64,
    mission: Option<Mission>,
}

impl Encoder {
    /// An encoder for a journal whose times count from `origin`.
    pub fn new(origin: Stamp) -> Self {
        Self {
            origin,
            scans: VecDeque::new(),
            plans: VecDeque::new(),
            next_id: 0,
            mission: None,
        }
    }

    fn t(&self, s: Stamp) -> i64 {
        ns(self.origin, s)
    }

    fn at<T>(&self, stamp: Stamp, v: T) -> At<T> {
        At {
            t: self.t(stamp),
            v,
        }
    }

    fn dr(&self, d: DeadReckoning) -> Dr {
        Dr {
            t: self.t(d.stamp),
            at_scan: d.at_scan.map(|(s, p)| (self.t(s), p)),
            v: d,
        }
    }

    fn scan(&mut self, scan: &Arc<Scan>, out: &mut Vec<Record>) -> u64 {
        if let Some((_, id)) = self.scans.iter().find(|(s, _)| Arc::ptr_eq(s, scan)) {
            return *id;
        }
        let id = self.next_id;
        self.next_id += 1;
        out.push(Record::Scan {
            id,
            t: self.t(scan.stamp),
            scan: Scan::clone(scan),
        });
        if self.scans.len() == REMEMBERED {
            self.scans.pop_front();
        }
        self.scans.push_back((scan.clone(), id));
        id
    }

    fn plan(&mut self, plan: &Arc<Plan>, out: &mut Vec<Record>) -> u64 {
        if let Some((_, id)) = self.plans.iter().find(|(p, _)| Arc::ptr_eq(p, plan)) {
            return *id;
        }
        let id = self.next_id;
        self.next_id += 1;
        out.push(Record::PlanValue {
            id,
            t: self.t(plan.stamp),
            plan: Plan::clone(plan),
        });
        if self.plans.len() == REMEMBERED {
            self.plans.pop_front();
        }
        self.plans.push_back((plan.clone(), id));
        id
    }

    /// The records of one entry: the scans and plans it refers to that were not written
    /// yet, then the entry itself.
    pub fn encode(&mut self, n: Numbered, out: &mut Vec<Record>) {
        let seq = n.seq;
        let rec = match n.entry {
            Entry::Config { core, config } => Record::Config {
                seq,
                core,
                config: Box::new(Config::clone(&config)),
            },
            Entry::Avoid {
                scan,
                plan,
                odometry,
                out: a,
            } => Record::Avoid {
                seq,
                scan: self.scan(&scan, out),
                plan: plan.map(|p| self.plan(&p, out)),
                odometry: odometry.map(|d| self.dr(d)),
                out: self.at(a.stamp, a),
            },
            Entry::Plan {
                scan,
                odometry,
                out: p,
            } => Record::Plan {
                seq,
                scan: self.scan(&scan, out),
                odometry: self.dr(odometry),
                plan: self.plan(&p, out),
            },
            Entry::Decide(d) => {
                let scan = d.scan.as_ref().map(|s| self.scan(s, out));
                let plan = d.plan.as_ref().map(|p| self.plan(p, out));
                Record::Decide(Box::new(DecideRec {
                    seq,
                    now: self.t(d.now),
                    scan,
                    avoidance: d.avoidance.map(|a| self.at(a.stamp, a)),
                    goal: self.at(d.goal.stamp, d.goal.clone()),
                    sensors: d.sensors.map(|s| self.at(s.stamp, s)),
                    link: d.link,
                    laser: d.laser,
                    estop: d.estop,
                    plan,
                    fix: d.fix.clone().map(|f| self.at(f.stamp, f)),
                    cmd: self.at(d.cmd.stamp, d.cmd),
                    trace: self.at(d.trace.stamp, d.trace.clone()),
                    odometry: self.dr(d.odometry),
                }))
            }
            Entry::GpsStart { now } => Record::GpsStart {
                seq,
                now: self.t(now),
            },
            Entry::GpsChunk { chunk, fixes } => Record::GpsChunk {
                seq,
                t: self.t(chunk.stamp),
                hex: hex::encode(&chunk.bytes),
                fixes,
            },
            Entry::GpsTick { now, fixes } => Record::GpsTick {
                seq,
                now: self.t(now),
                fixes,
            },
            Entry::GpsFix { fix } => Record::GpsFix {
                seq,
                fix: self.at(fix.stamp, fix),
            },
            Entry::GpsNavigate {
                now,
                sensors,
                pose,
                mission,
                out: goal,
            } => {
                let mission = (self.mission.as_ref() != Some(&mission)).then(|| {
                    self.mission = Some(mission.clone());
                    mission
                });
                Record::GpsNavigate {
                    seq,
                    now: self.t(now),
                    sensors: sensors.map(|s| self.at(s.stamp, s)),
                    pose: pose.map(|p| self.at(p.stamp, p)),
                    mission,
                    out: self.at(goal.stamp, goal),
                }
            }
            Entry::Pose { now, input, out: p } => Record::Pose {
                seq,
                now: self.t(now),
                input: match input {
                    PoseInput::Drive(c) => PoseInputRec::Drive(self.at(c.stamp, c)),
                    PoseInput::Sensors(s) => PoseInputRec::Sensors(self.at(s.stamp, s)),
                    PoseInput::Fix(f) => PoseInputRec::Fix(self.at(f.stamp, f)),
                    PoseInput::Tick => PoseInputRec::Tick,
                },
                out: p.map(|p| self.at(p.stamp, p)),
            },
        };
        out.push(rec);
    }
}

/// Puts recorded values back on a replay's clock.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    pub base: Stamp,
}

impl Clock {
    pub fn at(&self, t: i64) -> Stamp {
        at(self.base, t)
    }

    pub fn scan(&self, t: i64, mut scan: Scan) -> Scan {
        scan.stamp = self.at(t);
        scan
    }

    pub fn plan(&self, t: i64, mut plan: Plan) -> Plan {
        plan.stamp = self.at(t);
        plan
    }

    pub fn avoidance(&self, a: &At<Avoidance>) -> Avoidance {
        Avoidance {
            stamp: self.at(a.t),
            ..a.v
        }
    }

    pub fn goal(&self, g: &At<GoalDirection>) -> GoalDirection {
        GoalDirection {
            stamp: self.at(g.t),
            state: g.v.state.clone(),
        }
    }

    pub fn sensors(&self, s: &At<Sensors>) -> Sensors {
        Sensors {
            stamp: self.at(s.t),
            ..s.v
        }
    }

    pub fn cmd(&self, c: &At<DriveCommand>) -> DriveCommand {
        DriveCommand {
            stamp: self.at(c.t),
            ..c.v
        }
    }

    pub fn trace(&self, c: &At<DecisionTrace>) -> DecisionTrace {
        DecisionTrace {
            stamp: self.at(c.t),
            ..c.v.clone()
        }
    }

    pub fn fix(&self, f: &At<GpsFix>) -> GpsFix {
        GpsFix {
            stamp: self.at(f.t),
            ..f.v.clone()
        }
    }

    pub fn dr(&self, d: &Dr) -> DeadReckoning {
        DeadReckoning {
            stamp: self.at(d.t),
            at_scan: d.at_scan.map(|(t, p)| (self.at(t), p)),
            ..d.v
        }
    }

    pub fn pose(&self, p: &At<PoseEstimate>) -> PoseEstimate {
        PoseEstimate {
            stamp: self.at(p.t),
            ..p.v.clone()
        }
    }

    /// `None` when the hex text is not hex (a damaged record).
    pub fn chunk(&self, t: i64, text: &str) -> Option<NmeaChunk> {
        Some(NmeaChunk {
            stamp: self.at(t),
            bytes: hex::decode(text).ok()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use scout_types::{Meters, Radians, ScanDeviceInfo};

    #[test]
    fn floats_come_back_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let ranges: Vec<f32> = (0..20_000)
            .map(|i| match i % 3 {
                0 => rng.random_range(0.0f32..4.0),
                1 => f32::from_bits(rng.random_range(0x3000_0000u32..0x4200_0000)),
                _ => (rng.random_range(0u32..4000) as f32) / 1000.0,
            })
            .collect();
        let f64s: Vec<f64> = (0..20_000)
            .map(|_| {
                f64::from_bits(rng.random_range(0x3000_0000_0000_0000u64..0x4200_0000_0000_0000))
            })
            .collect();
        let scan = Scan {
            stamp: Stamp::now(),
            angle_min: Radians(f64s[0]),
            angle_step: Radians(f64s[1]),
            ranges_m: ranges.clone(),
            masked: Vec::new(),
            max_range: Meters(4.0),
            device: ScanDeviceInfo::default(),
        };
        let rec = Record::Scan { id: 1, t: -5, scan };
        let text = serde_json::to_vec(&rec).unwrap();
        let Record::Scan { scan: back, t, .. } = serde_json::from_slice(&text).unwrap() else {
            panic!("not a scan");
        };
        assert_eq!(t, -5);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.ranges_m), bits(&ranges));
        let text = serde_json::to_vec(&f64s).unwrap();
        let back: Vec<f64> = serde_json::from_slice(&text).unwrap();
        assert!(
            back.iter()
                .zip(&f64s)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }

    #[test]
    fn times_are_nanoseconds_either_side_of_the_origin() {
        let o = Stamp::now() + std::time::Duration::from_secs(10);
        let later = o + std::time::Duration::from_nanos(1_500);
        let earlier = o - std::time::Duration::from_millis(3);
        assert_eq!(ns(o, later), 1_500);
        assert_eq!(ns(o, earlier), -3_000_000);
        assert_eq!(at(o, ns(o, earlier)), earlier);
        assert_eq!(at(o, ns(o, later)), later);
    }

    #[test]
    fn a_scan_is_written_once_and_referred_to_after() {
        let origin = Stamp::now();
        let scan = Arc::new(Scan {
            stamp: origin,
            angle_min: Radians(0.0),
            angle_step: Radians(0.1),
            ranges_m: vec![1.0; 3],
            masked: vec![false, true],
            max_range: Meters(4.0),
            device: ScanDeviceInfo::default(),
        });
        let mut e = Encoder::new(origin);
        let mut out = Vec::new();
        let plan = Arc::new(Plan::without_path(
            origin,
            scout_types::plan::PlanState::NoGoal,
        ));
        let odometry = DeadReckoning {
            stamp: origin,
            pose: OdomPose::default(),
            at_scan: Some((origin, OdomPose::default())),
            goal: None,
            stall: None,
            line: None,
        };
        for seq in 0..2 {
            e.encode(
                Numbered {
                    seq,
                    entry: Entry::Plan {
                        scan: scan.clone(),
                        odometry,
                        out: plan.clone(),
                    },
                },
                &mut out,
            );
        }
        let kinds: Vec<_> = out
            .iter()
            .map(|r| match r {
                Record::Scan { .. } => "scan",
                Record::PlanValue { .. } => "plan value",
                Record::Plan { .. } => "plan",
                _ => "other",
            })
            .collect();
        assert_eq!(kinds, ["scan", "plan value", "plan", "plan"]);
    }
}
