use scout_sim::SimStatus;
use scout_types::Behaviour;

/// How a run reports on stdout as it goes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Progress {
    /// Nothing until the result.
    #[default]
    Off,
    /// A line every simulated second: goal distance, speed, behaviour, clearance, path, and
    /// the decision's reason.
    EverySecond,
    /// A line every `period_s` of simulated time with the pose and the motion (x, y, heading,
    /// v, ω), behaviour, clearance and reason: to read a manoeuvre decision by decision.
    Trace { period_s: f64 },
}

impl Progress {
    /// `--progress` / `--trace-every` as one value.
    pub fn of(progress: bool, trace_every: Option<f64>) -> Self {
        match trace_every {
            Some(period_s) => Self::Trace { period_s },
            None if progress => Self::EverySecond,
            None => Self::Off,
        }
    }
}

/// The lines of one run: which kind, and when the next is due.
#[derive(Debug)]
pub(crate) struct ProgressLines {
    progress: Progress,
    /// Simulated time of the next line, s.
    next_s: f64,
}

impl ProgressLines {
    pub(crate) fn new(progress: Progress) -> Self {
        Self {
            progress,
            next_s: 0.0,
        }
    }

    /// Whether this run prints anything as it goes.
    pub(crate) fn on(&self) -> bool {
        self.progress != Progress::Off
    }

    /// The line for `s`, if one is due; `reason` (the decision's) is read only then.
    pub(crate) fn line(
        &mut self,
        s: &SimStatus,
        behaviour: Behaviour,
        reason: impl FnOnce() -> String,
    ) -> Option<String> {
        let due = self.on() && s.time_s >= self.next_s;
        due.then(|| {
            let reason = reason();
            match self.progress {
                Progress::Trace { period_s } => {
                    self.next_s = s.time_s + period_s;
                    trace_line(s, behaviour, &reason)
                }
                _ => {
                    self.next_s = s.time_s.floor() + 1.0;
                    progress_line(s, behaviour, &reason)
                }
            }
        })
    }
}

fn behaviour_name(behaviour: Behaviour) -> String {
    serde_json::to_value(behaviour)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_else(|| format!("{behaviour:?}"))
}

/// One `--trace-every` line: where the robot is and how it moves (the simulator's truth), what
/// decided and why.
fn trace_line(s: &SimStatus, behaviour: Behaviour, reason: &str) -> String {
    format!(
        "t {:8.3} s  x {:7.2} y {:7.2} m  heading {:6.1}°  v {:5.2} m/s  ω {:5.2} rad/s  {:<13} clearance {:4.2} m  ({reason})",
        s.time_s,
        s.pose.x,
        s.pose.y,
        s.pose.yaw.to_degrees(),
        s.speed,
        s.turn_rate,
        behaviour_name(behaviour),
        s.clearance_m
    )
}

/// One line a simulated second: how far, how fast, who decided and why.
fn progress_line(s: &SimStatus, behaviour: Behaviour, reason: &str) -> String {
    let b = behaviour_name(behaviour);
    let faults = if s.faults.is_empty() {
        String::new()
    } else {
        format!("  faults {}", s.faults.join(","))
    };
    format!(
        "t {:6.1} s  goal {:6.1} m  speed {:5.2} m/s  {:<13} clearance {:4.2} m  path {:6.1} m{faults}  ({reason})",
        s.time_s, s.distance_to_goal, s.speed, b, s.clearance_m, s.path_m
    )
}
