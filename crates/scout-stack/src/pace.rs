use std::time::Duration;

/// Holds a paused clock back to a multiple of real time: each call to [`Pace::hold`] sleeps
/// the thread until real time has caught up with the virtual time since the start.
#[derive(Debug)]
pub(crate) struct Pace {
    /// Times real time; `None` (or not positive): as fast as possible.
    times: Option<f64>,
    real_start: std::time::Instant,
    virt_start: tokio::time::Instant,
}

impl Pace {
    pub(crate) fn new(times: Option<f64>) -> Self {
        Self {
            times,
            real_start: std::time::Instant::now(),
            virt_start: tokio::time::Instant::now(),
        }
    }

    pub(crate) fn hold(&self) {
        if let Some(x) = self.times.filter(|x| *x > 0.0) {
            let virt = self.virt_start.elapsed().as_secs_f64() / x;
            let real = self.real_start.elapsed().as_secs_f64();
            if virt > real {
                std::thread::sleep(Duration::from_secs_f64(virt - real));
            }
        }
    }
}
