//! The power actor: a thin shell that hands the sensor frames, the metres driven (the
//! arbiter's odometry), the positions the navigator steers by, the goal, the mission and the
//! e-stop to the [`PowerMonitor`] and the [`Responder`], publishes the state after each
//! sensor frame, and carries out the responder's actions through the [`Controls`]: the route
//! back as the mission, the e-stop.

use crate::monitor::PowerMonitor;
use crate::respond::{Action, Responder};
use scout_types::bus::{Bus, Controls};
use scout_types::config::Config;
use scout_types::pose::PoseEstimate;
use scout_types::power::PowerState;
use scout_types::{DeadReckoning, EStop, GoalDirection, GpsFix, Mission, Sensors};
use std::sync::Arc;
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// The channels the power actor reads and writes.
#[derive(Debug)]
pub struct PowerChannels {
    /// The board's frames: the pack voltage and the currents.
    pub sensors: watch::Receiver<Option<Sensors>>,
    /// The arbiter's dead reckoning: the metres driven.
    pub odometry: watch::Receiver<Option<DeadReckoning>>,
    /// The positions the navigator steers by: the estimate, else the trusted fix.
    pub pose: watch::Receiver<Option<PoseEstimate>>,
    pub fix: watch::Receiver<Option<GpsFix>>,
    /// The navigator's state: the active waypoint and its distance.
    pub goal: watch::Receiver<GoalDirection>,
    pub mission: watch::Receiver<Mission>,
    pub estop: watch::Receiver<EStop>,
    /// The state, after each sensor frame.
    pub power: watch::Sender<Option<PowerState>>,
    /// Where the response acts: the mission (the route back) and the e-stop.
    pub controls: Controls,
}

impl PowerChannels {
    /// The channels of a stack's bus: what the monitor reads, where its state goes
    /// (`power`), and the controls its response writes.
    pub fn of(bus: &Bus, controls: &Controls, power: watch::Sender<Option<PowerState>>) -> Self {
        Self {
            sensors: bus.sensors.clone(),
            odometry: bus.odometry.clone(),
            pose: bus.pose.clone(),
            fix: bus.fix.clone(),
            goal: bus.goal.clone(),
            mission: bus.mission.clone(),
            estop: bus.estop.clone(),
            power,
            controls: controls.clone(),
        }
    }
}

/// Handle of a running power actor.
#[derive(Debug, Clone)]
pub struct PowerHandle {
    token: CancellationToken,
}

impl PowerHandle {
    /// Starts the actor on `tracker`; it ends when `token` is cancelled.
    pub fn spawn(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        channels: PowerChannels,
    ) -> Self {
        let (battery, geodesy) = {
            let c = config.borrow();
            (c.battery.clone(), c.gps.geodesy)
        };
        let actor = Actor {
            token: token.clone(),
            config,
            ch: channels,
            monitor: PowerMonitor::new(battery),
            responder: Responder::new(geodesy),
            refusing: false,
        };
        tracker.spawn(actor.run());
        Self { token }
    }

    /// Stops the actor (the same as cancelling its token).
    pub fn shutdown(&self) {
        self.token.cancel();
    }
}

struct Actor {
    token: CancellationToken,
    config: watch::Receiver<Arc<Config>>,
    ch: PowerChannels,
    monitor: PowerMonitor,
    responder: Responder,
    /// The last sensor frame was refused (its warning is out).
    refusing: bool,
}

impl Actor {
    async fn run(mut self) {
        let mut open = [true; 8];
        let mission = self.ch.mission.borrow_and_update().clone();
        let acts = self.responder.mission(&mission);
        self.act(acts);
        loop {
            let ch = &mut self.ch;
            tokio::select! {
                biased;
                () = self.token.cancelled() => break,
                r = self.config.changed(), if open[0] => match r {
                    Ok(()) => {
                        let c = self.config.borrow_and_update().battery.clone();
                        self.monitor.set_params(c);
                    }
                    Err(_) => open[0] = false,
                },
                r = ch.estop.changed(), if open[1] => match r {
                    Ok(()) => {
                        let engaged = ch.estop.borrow_and_update().engaged;
                        let acts = self.responder.estop(engaged);
                        self.act(acts);
                    }
                    Err(_) => open[1] = false,
                },
                r = ch.mission.changed(), if open[2] => match r {
                    Ok(()) => {
                        let m = ch.mission.borrow_and_update().clone();
                        let acts = self.responder.mission(&m);
                        self.act(acts);
                    }
                    Err(_) => open[2] = false,
                },
                r = ch.sensors.changed(), if open[3] => match r {
                    Ok(()) => {
                        let frame = *ch.sensors.borrow_and_update();
                        if let Some(s) = frame {
                            self.frame(&s);
                        }
                    }
                    Err(_) => open[3] = false,
                },
                r = ch.odometry.changed(), if open[4] => match r {
                    Ok(()) => {
                        let pose = ch.odometry.borrow_and_update().as_ref().map(|d| d.pose);
                        if let Some(p) = pose {
                            self.monitor.odometry(p);
                        }
                    }
                    Err(_) => open[4] = false,
                },
                r = ch.pose.changed(), if open[5] => match r {
                    Ok(()) => {
                        let at = ch.pose.borrow_and_update().as_ref().map(|e| e.position);
                        if let Some(p) = at {
                            self.responder.position(p);
                        }
                    }
                    Err(_) => open[5] = false,
                },
                r = ch.fix.changed(), if open[6] => match r {
                    Ok(()) => {
                        // The navigator steers on the raw fix only without an estimate.
                        let at = ch
                            .fix
                            .borrow_and_update()
                            .as_ref()
                            .filter(|f| f.trusted)
                            .and_then(|f| f.position);
                        if let Some(p) = at
                            && ch.pose.borrow().is_none()
                        {
                            self.responder.position(p);
                        }
                    }
                    Err(_) => open[6] = false,
                },
                r = ch.goal.changed(), if open[7] => match r {
                    Ok(()) => {
                        let goal = ch.goal.borrow_and_update().state.clone();
                        let acts = self.responder.goal(&goal, &self.monitor);
                        self.act(acts);
                    }
                    Err(_) => open[7] = false,
                },
            }
        }
        tracing::debug!("power actor stopped");
    }

    fn frame(&mut self, s: &Sensors) {
        self.monitor.set_home_m(self.responder.home_m());
        let mut state = match self.monitor.sensors(s) {
            Ok(state) => {
                self.refusing = false;
                state
            }
            Err(e) => {
                // Counted in the state's `refused`. A board whose voltage sense is off sends
                // such a frame 20 times a second: the first of a run is a warning, the rest
                // are debug lines (the count shows on the dashboard).
                if self.refusing {
                    tracing::debug!(error = %e, "power: sensor frame refused");
                } else {
                    tracing::warn!(error = %e, "power: sensor frame refused (more are counted)");
                }
                self.refusing = true;
                self.monitor.state(s.stamp)
            }
        };
        let acts = self.responder.level(state.level, &state.reason);
        self.act(acts);
        state.reach = self.responder.reach();
        state.returning = self.responder.returning();
        state.note = self.responder.note().map(str::to_owned);
        self.ch.power.send_replace(Some(state));
    }

    fn act(&mut self, actions: Vec<Action>) {
        for a in actions {
            match a {
                Action::Fly(route) => {
                    let rev = self.ch.controls.set_waypoints(route);
                    self.responder.route_set(rev);
                }
                Action::EStop => self.ch.controls.set_estop(true),
                Action::Say(text) => tracing::warn!("power: {text}"),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scout_gps::geodesy::{east_north, offset};
    use scout_types::bus::channels;
    use scout_types::power::PowerLevel;
    use scout_types::{Amperes, Currents, FixQuality, GeoPoint, Stamp, Volts};
    use std::time::Duration;

    fn origin() -> GeoPoint {
        GeoPoint {
            lat_deg: 52.52,
            lon_deg: 13.405,
        }
    }

    fn fix(p: GeoPoint) -> GpsFix {
        GpsFix {
            stamp: Stamp::now(),
            utc_time_s: None,
            position: Some(p),
            altitude: None,
            quality: FixQuality::Gps,
            satellites: Some(9),
            hdop: Some(0.9),
            course_deg: None,
            speed: None,
            true_heading_deg: None,
            magnetic_variation_deg: None,
            trusted: true,
            distrust: None,
        }
    }

    fn frame(seq: u32, amps: f64) -> Sensors {
        Sensors {
            stamp: Stamp::now(),
            seq,
            board_time_ms: seq * 100,
            heading: None,
            ultrasonic: Default::default(),
            currents: Currents {
                electronics: Amperes(1.0),
                motors: Amperes(amps - 1.0),
            },
            battery: Volts(13.2),
        }
    }

    /// The shell end to end on paused time: frames in, the state out; at "return" the route
    /// back is the mission (ending at the start), at "stop" the e-stop, engaged again when
    /// released.
    #[tokio::test(start_paused = true)]
    async fn the_actor_turns_the_robot_home_then_stops_it() {
        let mut config = Config::default();
        // 0.1 Wh usable; 13.2 V × 10 A = 132 W: return (50 %) after about 1.4 s.
        config.battery.usable_wh = 0.1;
        config.battery.hold_s = 0.0;
        let (bus, controls, tx) = channels(config, Stamp::now());
        let tracker = TaskTracker::new();
        let token = CancellationToken::new();
        let mut power = bus.power.clone();
        let _h = PowerHandle::spawn(
            &tracker,
            token.clone(),
            bus.config.clone(),
            PowerChannels::of(&bus, &controls, tx.power),
        );
        tokio::task::yield_now().await;
        controls.set_waypoints(vec![offset(origin(), 0.0, 100.0)]);
        let user_rev = bus.mission.borrow().revision;
        tokio::time::sleep(Duration::from_millis(10)).await;
        // 20 m north, a fix every metre.
        for i in 0..=20 {
            tx.fix
                .send_replace(Some(fix(offset(origin(), 0.0, f64::from(i)))));
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        let mut seq = 0;
        let mut state = None;
        while seq < 100 {
            seq += 1;
            tx.sensors.send_replace(Some(frame(seq, 10.0)));
            tokio::time::sleep(Duration::from_millis(100)).await;
            let s = power.borrow_and_update().clone();
            if let Some(s) = s
                && s.level >= PowerLevel::Return
            {
                state = Some(s);
                break;
            }
        }
        let s = state.expect("return reached");
        assert_eq!(s.level, PowerLevel::Return, "{s:?}");
        let m = bus.mission.borrow().clone();
        assert!(m.revision > user_rev);
        assert_eq!(m.waypoints.last(), Some(&origin()), "{m:?}");
        let (_, n) = east_north(origin(), m.waypoints[0]);
        assert!((14.0..20.0).contains(&n), "{n}");
        // The next frame carries the response.
        tx.sensors.send_replace(Some(frame(seq + 1, 10.0)));
        tokio::time::sleep(Duration::from_millis(100)).await;
        let s = power.borrow_and_update().clone().unwrap();
        assert!(s.returning, "{s:?}");
        assert!(
            s.note.as_deref().unwrap_or("").contains("returning"),
            "{s:?}"
        );
        // On to "stop" (90 %): the e-stop.
        for i in 0..40 {
            tx.sensors.send_replace(Some(frame(seq + 2 + i, 10.0)));
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        assert_eq!(power.borrow().as_ref().unwrap().level, PowerLevel::Stop);
        assert!(bus.estop.borrow().engaged);
        controls.set_estop(false);
        tokio::time::sleep(Duration::from_millis(10)).await;
        assert!(bus.estop.borrow().engaged, "engaged again");
        token.cancel();
        tracker.close();
        tracker.wait().await;
    }
}
