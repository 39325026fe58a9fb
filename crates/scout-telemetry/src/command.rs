//! Commands from a GUI: parsed and validated without I/O, then applied to the
//! [`Controls`] by the [`Commander`], which both the web page and Foxglove use.
//!
//! A command is answered `{"type":"ack","cmd":…,…}` or
//! `{"type":"error","cmd":…,"message":…}`; a refused command changes nothing and is counted in
//! [`TelemetryHealth::commands_refused`] by kind (`parse`, `unknown_cmd`, `invalid`,
//! `out_of_range`, `not_live`, `unknown_key`, `unauthorized`, `forbidden`, `too_large`).

use scout_types::GeoPoint;
use scout_types::bus::Controls;
use scout_types::config::{Config, ConfigIssue};
use scout_types::health::TelemetryHealth;
use serde_json::{Map, Value, json};
use std::sync::{Arc, Mutex, MutexGuard};
use tokio::sync::{mpsc, watch};

/// Most waypoints in one mission.
pub const MAX_WAYPOINTS: usize = 1000;

/// A command, already checked for shape and coordinate ranges.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Replace the mission by one goal.
    SetGoal(GeoPoint),
    /// Replace the mission (an empty list clears the goal).
    SetWaypoints(Vec<GeoPoint>),
    /// A mission file's text (GPX, GeoJSON or TOML; the format from `name`, else the
    /// content), read by `scout-mission`; with `apply` false only read and answered, so the
    /// page can show it and ask before it is flown.
    LoadMission {
        name: String,
        text: String,
        apply: bool,
    },
    /// Change one live parameter (validated against the config by [`plan`]).
    SetParam {
        key: String,
        value: Value,
    },
    EStop,
    Resume,
}

impl Command {
    /// The wire name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::SetGoal(_) => "set_goal",
            Self::SetWaypoints(_) => "set_waypoints",
            Self::LoadMission { .. } => "load_mission",
            Self::SetParam { .. } => "set_param",
            Self::EStop => "estop",
            Self::Resume => "resume",
        }
    }
}

/// What a refused command was, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{message}", cmd.as_ref().map(|c| format!("{c}: ")).unwrap_or_default())]
pub struct CommandError {
    /// The command's name, when it could be read.
    pub cmd: Option<String>,
    /// Counter kind in the health (`parse`, `out_of_range`, ...).
    pub kind: &'static str,
    pub message: String,
}

impl CommandError {
    fn new(cmd: Option<&str>, kind: &'static str, message: impl Into<String>) -> Self {
        Self {
            cmd: cmd.map(str::to_owned),
            kind,
            message: message.into(),
        }
    }

    /// The wire reply.
    pub fn to_reply(&self, id: Option<&Value>) -> Value {
        let mut v =
            json!({"type": "error", "cmd": self.cmd, "kind": self.kind, "message": self.message});
        if let (Some(id), Some(obj)) = (id, v.as_object_mut()) {
            obj.insert("id".into(), id.clone());
        }
        v
    }
}

impl From<ConfigIssue> for CommandError {
    fn from(issue: ConfigIssue) -> Self {
        let kind = match issue {
            ConfigIssue::OutOfRange { .. } => "out_of_range",
            ConfigIssue::UnknownKey { .. } => "unknown_key",
            ConfigIssue::NotLive { .. } => "not_live",
            ConfigIssue::Invalid { .. } | ConfigIssue::Inconsistent { .. } => "invalid",
        };
        Self::new(Some("set_param"), kind, issue.to_string())
    }
}

/// An accepted command's reply: `{"type":"ack","cmd":…}` plus details.
#[derive(Debug, Clone, PartialEq)]
pub struct Ack(pub Value);

impl Ack {
    fn new(cmd: &str, details: Value) -> Self {
        let mut v = json!({"type": "ack", "cmd": cmd});
        if let (Some(obj), Value::Object(d)) = (v.as_object_mut(), details) {
            obj.extend(d);
        }
        Self(v)
    }

    /// The wire reply, with the client's `id` echoed.
    pub fn to_reply(&self, id: Option<&Value>) -> Value {
        let mut v = self.0.clone();
        if let (Some(id), Some(obj)) = (id, v.as_object_mut()) {
            obj.insert("id".into(), id.clone());
        }
        v
    }
}

const COMMANDS: &str = "set_goal, set_waypoints, load_mission, set_param, estop, resume";

/// Parses one JSON command. Returns the command and the client's optional `id` (echoed in
/// the reply). Every field is checked: unknown fields are refused (a typo must not be
/// silently ignored), coordinates must be finite and in range.
pub fn parse_command(text: &str) -> Result<(Command, Option<Value>), CommandError> {
    let value: Value = serde_json::from_str(text)
        .map_err(|e| CommandError::new(None, "parse", format!("not JSON: {e}")))?;
    let Value::Object(mut obj) = value else {
        return Err(CommandError::new(
            None,
            "parse",
            "expected a JSON object like {\"cmd\":\"estop\"}",
        ));
    };
    let id = obj.remove("id");
    let cmd = match obj.remove("cmd") {
        Some(Value::String(s)) => s,
        Some(other) => {
            return Err(CommandError::new(
                None,
                "parse",
                format!("\"cmd\" must be a string, got {other}"),
            ));
        }
        None => {
            return Err(CommandError::new(
                None,
                "parse",
                format!("missing \"cmd\" (one of {COMMANDS})"),
            ));
        }
    };
    let c = Some(cmd.as_str());
    let command = match cmd.as_str() {
        "set_goal" => {
            only_fields(c, &obj, &["lat", "lon"])?;
            let lat = number(c, &obj, "lat")?;
            let lon = number(c, &obj, "lon")?;
            Command::SetGoal(point(c, "", lat, lon)?)
        }
        "set_waypoints" => {
            only_fields(c, &obj, &["points"])?;
            let Some(points) = obj.get("points") else {
                return Err(CommandError::new(
                    c,
                    "invalid",
                    "missing \"points\" (a list of [lat, lon])",
                ));
            };
            let Value::Array(points) = points else {
                return Err(CommandError::new(
                    c,
                    "invalid",
                    format!("\"points\" must be a list of [lat, lon], got {points}"),
                ));
            };
            if points.len() > MAX_WAYPOINTS {
                return Err(CommandError::new(
                    c,
                    "out_of_range",
                    format!(
                        "{} waypoints: at most {MAX_WAYPOINTS} are accepted",
                        points.len()
                    ),
                ));
            }
            let mut out = Vec::with_capacity(points.len());
            for (i, p) in points.iter().enumerate() {
                let pair = match p {
                    Value::Array(a) if a.len() == 2 => (a[0].as_f64(), a[1].as_f64()),
                    Value::Object(o) => (
                        o.get("lat").and_then(Value::as_f64),
                        o.get("lon").and_then(Value::as_f64),
                    ),
                    _ => (None, None),
                };
                let (Some(lat), Some(lon)) = pair else {
                    return Err(CommandError::new(
                        c,
                        "invalid",
                        format!("points[{i}]: expected [lat, lon] numbers, got {p}"),
                    ));
                };
                out.push(point(c, &format!("points[{i}]: "), lat, lon)?);
            }
            Command::SetWaypoints(out)
        }
        "load_mission" => {
            only_fields(c, &obj, &["name", "text", "apply"])?;
            let text = match obj.get("text") {
                Some(Value::String(t)) => t.clone(),
                _ => {
                    return Err(CommandError::new(
                        c,
                        "invalid",
                        "\"text\" must be the mission file's text (GPX, GeoJSON or TOML)",
                    ));
                }
            };
            let name = match obj.get("name") {
                None | Some(Value::Null) => String::new(),
                Some(Value::String(n)) => n.clone(),
                Some(other) => {
                    return Err(CommandError::new(
                        c,
                        "invalid",
                        format!("\"name\" must be the file's name, got {other}"),
                    ));
                }
            };
            let apply = match obj.get("apply") {
                None => true,
                Some(Value::Bool(b)) => *b,
                Some(other) => {
                    return Err(CommandError::new(
                        c,
                        "invalid",
                        format!("\"apply\" must be true or false, got {other}"),
                    ));
                }
            };
            Command::LoadMission { name, text, apply }
        }
        "set_param" => {
            only_fields(c, &obj, &["key", "value"])?;
            let key = match obj.get("key") {
                Some(Value::String(k)) if !k.is_empty() => k.clone(),
                Some(other) => {
                    return Err(CommandError::new(
                        c,
                        "invalid",
                        format!(
                            "\"key\" must be a non-empty string like \"fuzzy.k_a\", got {other}"
                        ),
                    ));
                }
                None => return Err(CommandError::new(c, "invalid", "missing \"key\"")),
            };
            let Some(value) = obj.get("value").cloned() else {
                return Err(CommandError::new(
                    c,
                    "invalid",
                    format!("missing \"value\" for {key}"),
                ));
            };
            Command::SetParam { key, value }
        }
        "estop" => {
            only_fields(c, &obj, &[])?;
            Command::EStop
        }
        "resume" => {
            only_fields(c, &obj, &[])?;
            Command::Resume
        }
        other => {
            return Err(CommandError::new(
                Some(other),
                "unknown_cmd",
                format!("unknown command {other:?}; expected one of {COMMANDS}"),
            ));
        }
    };
    Ok((command, id))
}

fn only_fields(
    cmd: Option<&str>,
    obj: &Map<String, Value>,
    allowed: &[&str],
) -> Result<(), CommandError> {
    match obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        None => Ok(()),
        Some(k) => Err(CommandError::new(
            cmd,
            "invalid",
            if allowed.is_empty() {
                format!("unexpected field {k:?}; this command takes none")
            } else {
                format!("unexpected field {k:?}; expected {}", allowed.join(", "))
            },
        )),
    }
}

fn number(cmd: Option<&str>, obj: &Map<String, Value>, key: &str) -> Result<f64, CommandError> {
    match obj.get(key) {
        Some(v) => v.as_f64().ok_or_else(|| {
            CommandError::new(cmd, "invalid", format!("{key} must be a number, got {v}"))
        }),
        None => Err(CommandError::new(
            cmd,
            "invalid",
            format!("missing {key:?}"),
        )),
    }
}

fn point(cmd: Option<&str>, at: &str, lat: f64, lon: f64) -> Result<GeoPoint, CommandError> {
    if !(-90.0..=90.0).contains(&lat) {
        return Err(CommandError::new(
            cmd,
            "out_of_range",
            format!("{at}lat {lat} is out of range: valid is -90 to 90 degrees"),
        ));
    }
    if !(-180.0..=180.0).contains(&lon) {
        return Err(CommandError::new(
            cmd,
            "out_of_range",
            format!("{at}lon {lon} is out of range: valid is -180 to 180 degrees"),
        ));
    }
    GeoPoint::new(lat, lon).ok_or_else(|| {
        CommandError::new(
            cmd,
            "invalid",
            format!("{at}lat/lon must be finite numbers"),
        )
    })
}

/// What applying a command will do, decided against the current config.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Mission(Vec<GeoPoint>),
    /// A mission file read and validated: flown when `apply`, else only described.
    MissionFile {
        plan: Box<scout_mission::MissionPlan>,
        apply: bool,
    },
    /// The validated next config, and the key/value that made it.
    Config {
        next: Box<Config>,
        key: String,
        value: f64,
    },
    EStop(bool),
}

/// Decides what `cmd` does to a stack running `config`; a parameter change is validated by
/// [`Config::with_param`] (the config file's rules).
pub fn plan(cmd: Command, config: &Config) -> Result<Action, CommandError> {
    Ok(match cmd {
        Command::SetGoal(p) => Action::Mission(vec![p]),
        Command::SetWaypoints(ps) => Action::Mission(ps),
        Command::LoadMission { name, text, apply } => {
            let format = scout_mission::Format::guess(&name, text.as_bytes());
            let plan = scout_mission::parse(text.as_bytes(), format, config.gps.arrival_radius_m)
                .map_err(|e| {
                let kind = match e {
                    scout_mission::MissionError::TooMany { .. }
                    | scout_mission::MissionError::TooLarge { .. } => "too_large",
                    _ => "invalid",
                };
                let file = if name.is_empty() {
                    "mission"
                } else {
                    name.as_str()
                };
                CommandError::new(Some("load_mission"), kind, format!("{file}: {e}"))
            })?;
            Action::MissionFile {
                plan: Box::new(plan),
                apply,
            }
        }
        Command::SetParam { key, value } => {
            let next = config.with_param(&key, &value)?;
            let value = next.get_param(&key).unwrap_or(f64::NAN);
            Action::Config {
                next: Box::new(next),
                key,
                value,
            }
        }
        Command::EStop => Action::EStop(true),
        Command::Resume => Action::EStop(false),
    })
}

/// The telemetry health, shared by every client task and published on change.
#[derive(Debug)]
pub struct HealthBook {
    inner: Mutex<TelemetryHealth>,
    tx: watch::Sender<TelemetryHealth>,
}

impl HealthBook {
    pub fn new(tx: watch::Sender<TelemetryHealth>) -> Self {
        let current = tx.borrow().clone();
        Self {
            inner: Mutex::new(current),
            tx,
        }
    }

    fn lock(&self) -> MutexGuard<'_, TelemetryHealth> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Changes the health and publishes it.
    pub fn update(&self, f: impl FnOnce(&mut TelemetryHealth)) {
        let mut h = self.lock();
        f(&mut h);
        self.tx.send_replace(h.clone());
    }

    pub fn get(&self) -> TelemetryHealth {
        self.lock().clone()
    }

    pub fn refused(&self, kind: &str, message: &str) {
        self.update(|h| h.commands_refused.record(kind, message));
    }
}

/// A line for the Foxglove `/log` topic and the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEvent {
    pub level: LogLevel,
    pub message: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    Info,
    Warning,
    /// The stack stopped because of a fault (an actor that died).
    Error,
}

/// Applies commands to the stack's [`Controls`], counting every outcome.
#[derive(Debug, Clone)]
pub struct Commander {
    controls: Controls,
    health: Arc<HealthBook>,
    events: Option<mpsc::Sender<LogEvent>>,
}

impl Commander {
    pub fn new(
        controls: Controls,
        health: Arc<HealthBook>,
        events: Option<mpsc::Sender<LogEvent>>,
    ) -> Self {
        Self {
            controls,
            health,
            events,
        }
    }

    pub fn health(&self) -> &Arc<HealthBook> {
        &self.health
    }

    /// The current config.
    pub fn config(&self) -> Arc<Config> {
        self.controls.config.borrow().clone()
    }

    /// Parses, validates and applies one JSON command from `source` ("web", "foxglove"),
    /// returning the reply to send.
    pub fn execute_text(&self, text: &str, source: &str) -> Value {
        match parse_command(text) {
            Ok((cmd, id)) => match self.execute(cmd, source) {
                Ok(ack) => ack.to_reply(id.as_ref()),
                Err(e) => e.to_reply(id.as_ref()),
            },
            Err(e) => {
                self.refuse(&e, source);
                e.to_reply(None)
            }
        }
    }

    /// Counts and logs a refusal that happened before [`Commander::execute`] (parse errors,
    /// oversized messages).
    pub fn refuse(&self, e: &CommandError, source: &str) {
        tracing::warn!(source, kind = e.kind, "command refused: {e}");
        self.health.refused(e.kind, &e.to_string());
        self.event(LogLevel::Warning, format!("{source}: refused {e}"));
    }

    /// Validates and applies `cmd`.
    pub fn execute(&self, cmd: Command, source: &str) -> Result<Ack, CommandError> {
        let name = cmd.name();
        let result = self.apply(cmd);
        match &result {
            Ok(ack) => {
                tracing::info!(source, "command {name}: {}", ack.0);
                self.health.update(|h| h.commands_ok += 1);
                self.event(LogLevel::Info, format!("{source}: {name} {}", ack.0));
            }
            Err(e) => self.refuse(e, source),
        }
        result
    }

    fn apply(&self, cmd: Command) -> Result<Ack, CommandError> {
        let name = cmd.name();
        // A parameter change is computed outside the watch lock (readers never wait on it)
        // and written only if nobody changed the config meanwhile; otherwise recomputed.
        for _ in 0..8 {
            let base = self.config();
            let action = plan(cmd.clone(), &base)?;
            match action {
                Action::Mission(points) => {
                    let n = points.len();
                    let first = points.first().map(|p| json!([p.lat_deg, p.lon_deg]));
                    self.controls.set_waypoints(points);
                    return Ok(Ack::new(name, json!({"waypoints": n, "first": first})));
                }
                Action::MissionFile { plan, apply } => {
                    let points: Vec<Value> = plan
                        .waypoints
                        .iter()
                        .map(|w| json!([w.point.lat_deg, w.point.lon_deg]))
                        .collect();
                    let details = json!({
                        "waypoints": points.len(),
                        "points": points,
                        "options": plan.options(),
                        "names": plan.waypoints.iter().map(|w| w.name.clone()).collect::<Vec<_>>(),
                        "name": plan.name,
                        "format": plan.format.as_str(),
                        "source": plan.source,
                        "length_m": (plan.length_m() * 10.0).round() / 10.0,
                        "applied": apply,
                    });
                    if apply {
                        self.controls.set_mission(plan.points(), plan.options());
                    }
                    return Ok(Ack::new(name, details));
                }
                Action::EStop(engaged) => {
                    self.controls.set_estop(engaged);
                    return Ok(Ack::new(name, json!({"estop": engaged})));
                }
                Action::Config { next, key, value } => {
                    let next: Arc<Config> = Arc::new(*next);
                    let written = self.controls.config.send_if_modified(|cur| {
                        if Arc::ptr_eq(cur, &base) {
                            *cur = next.clone();
                            true
                        } else {
                            false
                        }
                    });
                    if written {
                        return Ok(Ack::new(name, json!({"key": key, "value": value})));
                    }
                }
            }
        }
        Err(CommandError::new(
            Some(name),
            "busy",
            "the config kept changing while this change was validated; try again",
        ))
    }

    fn event(&self, level: LogLevel, message: String) {
        if let Some(tx) = &self.events {
            // The log topic is best effort; a full queue must never hold up a command.
            let _ = tx.try_send(LogEvent { level, message });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scout_types::{Stamp, bus};

    fn err(text: &str) -> CommandError {
        parse_command(text).unwrap_err()
    }

    #[test]
    fn parses_every_command() {
        assert_eq!(
            parse_command(r#"{"cmd":"set_goal","lat":48.1,"lon":11.5,"id":3}"#).unwrap(),
            (
                Command::SetGoal(GeoPoint::new(48.1, 11.5).unwrap()),
                Some(json!(3))
            )
        );
        let (c, _) =
            parse_command(r#"{"cmd":"set_waypoints","points":[[1,2],{"lat":3,"lon":4}]}"#).unwrap();
        assert_eq!(
            c,
            Command::SetWaypoints(vec![
                GeoPoint::new(1.0, 2.0).unwrap(),
                GeoPoint::new(3.0, 4.0).unwrap()
            ])
        );
        assert_eq!(
            parse_command(r#"{"cmd":"estop"}"#).unwrap().0,
            Command::EStop
        );
        assert_eq!(
            parse_command(r#"{"cmd":"resume"}"#).unwrap().0,
            Command::Resume
        );
        assert_eq!(
            parse_command(r#"{"cmd":"set_param","key":"fuzzy.k_a","value":0.5}"#)
                .unwrap()
                .0,
            Command::SetParam {
                key: "fuzzy.k_a".into(),
                value: json!(0.5)
            }
        );
    }

    #[test]
    fn errors_name_what_was_wrong() {
        assert!(err("{").message.starts_with("not JSON"));
        assert!(err("[1]").message.contains("JSON object"));
        assert!(err(r#"{"lat":1}"#).message.contains("missing \"cmd\""));
        let e = err(r#"{"cmd":"fly"}"#);
        assert_eq!((e.kind, e.cmd.as_deref()), ("unknown_cmd", Some("fly")));
        let e = err(r#"{"cmd":"set_goal","lat":91,"lon":0}"#);
        assert_eq!(e.kind, "out_of_range");
        assert!(e.message.contains("lat 91"), "{e}");
        let e = err(r#"{"cmd":"set_goal","lat":1,"lon":-180.5}"#);
        assert!(e.message.contains("lon -180.5"), "{e}");
        assert!(
            err(r#"{"cmd":"set_goal","lat":"1","lon":2}"#)
                .message
                .contains("lat must be a number")
        );
        assert!(
            err(r#"{"cmd":"set_goal","lat":1}"#)
                .message
                .contains("missing \"lon\"")
        );
        assert!(
            err(r#"{"cmd":"set_goal","lat":1,"lng":2}"#)
                .message
                .contains("\"lng\"")
        );
        let e = err(r#"{"cmd":"set_waypoints","points":[[1,2],[95,0]]}"#);
        assert!(e.message.starts_with("points[1]: lat 95"), "{e}");
        assert!(
            err(r#"{"cmd":"set_waypoints","points":[[1]]}"#)
                .message
                .contains("points[0]")
        );
        assert!(
            err(r#"{"cmd":"set_waypoints","points":5}"#)
                .message
                .contains("list")
        );
        assert!(
            err(r#"{"cmd":"set_param","value":1}"#)
                .message
                .contains("missing \"key\"")
        );
        assert!(
            err(r#"{"cmd":"set_param","key":"fuzzy.k_a"}"#)
                .message
                .contains("missing \"value\"")
        );
        assert!(
            err(r#"{"cmd":"estop","now":true}"#)
                .message
                .contains("takes none")
        );
    }

    #[test]
    fn plan_validates_params_like_the_config_file() {
        let c = Config::default();
        let cmd = |k: &str, v: Value| Command::SetParam {
            key: k.into(),
            value: v,
        };
        match plan(cmd("fuzzy.k_a", json!(0.5)), &c).unwrap() {
            Action::Config { next, value, .. } => {
                assert_eq!(next.fuzzy.k_a, 0.5);
                assert_eq!(value, 0.5);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            plan(cmd("fuzzy.k_a", json!(-1)), &c).unwrap_err().kind,
            "out_of_range"
        );
        assert_eq!(
            plan(cmd("fuzzy.k_a", json!("x")), &c).unwrap_err().kind,
            "invalid"
        );
        assert_eq!(
            plan(cmd("fuzy.k_a", json!(1)), &c).unwrap_err().kind,
            "unknown_key"
        );
        assert_eq!(
            plan(cmd("telemetry.rate_hz", json!(10)), &c)
                .unwrap_err()
                .kind,
            "not_live"
        );
    }

    #[tokio::test]
    async fn commander_applies_and_counts() {
        let (bus, controls, senders) = bus::channels(Config::default(), Stamp::now());
        let health = Arc::new(HealthBook::new(senders.telemetry_health));
        let cmdr = Commander::new(controls, health, None);
        let r = cmdr.execute_text(r#"{"cmd":"set_goal","lat":48.0,"lon":11.0}"#, "test");
        assert_eq!(r["type"], "ack", "{r}");
        assert_eq!(bus.mission.borrow().waypoints.len(), 1);
        let r = cmdr.execute_text(
            r#"{"cmd":"set_param","key":"fuzzy.k_a","value":0.7,"id":"a"}"#,
            "test",
        );
        assert_eq!(
            (r["type"].as_str(), r["id"].as_str()),
            (Some("ack"), Some("a"))
        );
        assert_eq!(bus.config.borrow().fuzzy.k_a, 0.7);
        let r = cmdr.execute_text(
            r#"{"cmd":"set_param","key":"fuzzy.k_a","value":99}"#,
            "test",
        );
        assert_eq!(r["type"], "error");
        assert_eq!(r["cmd"], "set_param");
        assert_eq!(bus.config.borrow().fuzzy.k_a, 0.7);
        let r = cmdr.execute_text("nonsense", "test");
        assert_eq!(r["type"], "error");
        assert!(r["cmd"].is_null());
        let h = bus.telemetry_health.borrow().clone();
        assert_eq!(h.commands_ok, 2);
        assert_eq!(h.commands_refused.total(), 2);
        assert_eq!(h.commands_refused.counts["out_of_range"], 1);
        assert_eq!(h.commands_refused.counts["parse"], 1);
    }

    #[tokio::test]
    async fn a_mission_file_is_read_shown_and_then_flown() {
        let (bus, controls, senders) = bus::channels(Config::default(), Stamp::now());
        let health = Arc::new(HealthBook::new(senders.telemetry_health));
        let cmdr = Commander::new(controls, health, None);
        let toml = "[[waypoint]]\nlat = 48.0\nlon = 11.0\n\n[[waypoint]]\nname = \"gate\"\n\
                    lat = 48.0005\nlon = 11.0\npause_s = 5\n";
        let cmd = |apply: bool| {
            json!({"cmd": "load_mission", "name": "m.toml", "text": toml, "apply": apply})
                .to_string()
        };
        // A preview: described, nothing flown.
        let r = cmdr.execute_text(&cmd(false), "test");
        assert_eq!(r["type"], "ack", "{r}");
        assert_eq!(r["waypoints"], 2);
        assert_eq!(r["points"][1], json!([48.0005, 11.0]));
        assert_eq!(r["options"][1]["pause_s"], 5.0);
        assert_eq!(r["names"][1], "gate");
        assert_eq!(r["applied"], false);
        assert!(bus.mission.borrow().waypoints.is_empty());
        // Applied: the mission with its options.
        let r = cmdr.execute_text(&cmd(true), "test");
        assert_eq!(r["applied"], true, "{r}");
        let m = bus.mission.borrow().clone();
        assert_eq!(m.waypoints.len(), 2);
        assert_eq!(m.options(1).pause_s, Some(5.0));
        // A broken file is refused with its place, and changes nothing.
        let bad = json!({"cmd": "load_mission", "name": "m.toml",
                         "text": "[[waypoint]]\nlat = 98\nlon = 1\n"})
        .to_string();
        let r = cmdr.execute_text(&bad, "test");
        assert_eq!(
            (r["type"].as_str(), r["kind"].as_str()),
            (Some("error"), Some("invalid"))
        );
        let msg = r["message"].as_str().unwrap();
        assert!(
            msg.starts_with("m.toml: waypoint 1 (line 1): lat 98"),
            "{msg}"
        );
        assert_eq!(bus.mission.borrow().revision, m.revision);
        assert!(
            err(r#"{"cmd":"load_mission","text":5}"#)
                .message
                .contains("mission file's text")
        );
        assert!(
            err(r#"{"cmd":"load_mission","text":"","apply":"yes"}"#)
                .message
                .contains("true or false")
        );
    }
}
