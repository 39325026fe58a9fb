//! The safety stop: inputs that are missing, stale or not finite stop the robot.

use crate::inputs::ArbiterInputs;
use crate::params::Params;
use scout_types::Stamp;
use scout_types::health::LinkState;

/// Why the inputs are not fit to drive on, if they are not.
pub fn stale_reason(inputs: &ArbiterInputs, params: &Params, now: Stamp) -> Option<String> {
    let scan_limit = params.stale_scan_s;
    let Some(scan) = inputs.scan.as_deref() else {
        return Some("no scan yet".into());
    };
    let age = scan.age(now).as_secs_f64();
    if age > scan_limit {
        return Some(format!("scan {age:.2} s old (limit {scan_limit:.2} s)"));
    }
    if inputs.laser != LinkState::Connected {
        return Some(format!("laser {:?}", inputs.laser).to_lowercase());
    }
    if inputs.link != LinkState::Connected {
        return Some(format!("ARM link {:?}", inputs.link).to_lowercase());
    }
    let link_limit = params.stale_link_s;
    match inputs.sensors.as_ref() {
        None => return Some("no sensor frame from the ARM board yet".into()),
        Some(s) => {
            let age = now.saturating_duration_since(s.stamp).as_secs_f64();
            if age > link_limit {
                return Some(format!(
                    "sensor frame {age:.2} s old (limit {link_limit:.2} s)"
                ));
            }
        }
    }
    match inputs.avoidance {
        None => Some("no avoidance output yet".into()),
        Some(av) => {
            let age = now.saturating_duration_since(av.stamp).as_secs_f64();
            if age > scan_limit {
                Some(format!(
                    "avoidance output {age:.2} s old (limit {scan_limit:.2} s)"
                ))
            } else if !av.gamma.0.is_finite() || !av.speed.0.is_finite() {
                Some("avoidance output is not finite".into())
            } else {
                None
            }
        }
    }
}
