//! The logic of `scout nmea check` and `scout nav goal`, as library functions (the CLI modules
//! only parse arguments and print).

use crate::GpsError;
use crate::acceptance::hms;
use crate::geodesy;
use crate::ingest::{GpsIngest, IngestEvent};
use scout_types::angle::{bearing_to_robot_rad, true_heading_deg};
use scout_types::config::{Config, GpsParams};
use scout_types::{GeoPoint, GpsFix, Stamp};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::path::Path;

/// What one log replay found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NmeaSummary {
    pub file: String,
    /// Lines in the file (`\n`-terminated, plus a last unterminated one, which is read as a
    /// line like the others).
    pub lines: u64,
    /// Sentences with a good checksum that `nmea::parse_str` read.
    pub sentences: u64,
    /// Rejected input by kind (`checksum`, `non_ascii`, `too_long`, `truncated`,
    /// `no_checksum`, `parse`, `out_of_range`).
    pub errors: BTreeMap<String, u64>,
    /// Good-checksum sentences of types the parser does not know (proprietary): not errors.
    pub ignored: u64,
    /// Distinct UTC times of epochs with a valid position from a good-checksum sentence (a time
    /// that recurs anywhere in the log counts once).
    pub fixes: u64,
    /// Fixes that also passed acceptance and the hysteresis.
    pub trusted: u64,
    /// Highest number of fixes within one UTC second.
    pub max_rate_hz: f64,
    /// UTC time of the first and last trusted fix, `hh:mm:ss.ss`.
    pub first_trusted: Option<String>,
    pub last_trusted: Option<String>,
    /// Fixes not trusted, by reason (`quality`, `hdop`, `hysteresis`, `jump`, ...).
    pub rejected: BTreeMap<String, u64>,
    /// Counted fixes carrying the magnetic variation (`gps.declination_source`): given by
    /// their RMC, or carried from the last RMC into an epoch without one.
    pub variation_fixes: u64,
    /// The smallest and largest of those variations, deg east positive.
    pub variation_deg: Option<[f64; 2]>,
}

impl fmt::Display for NmeaSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}", self.file)?;
        writeln!(f, "  lines:        {}", self.lines)?;
        writeln!(
            f,
            "  sentences:    {} parsed, {} ignored (unknown type)",
            self.sentences, self.ignored
        )?;
        let total: u64 = self.errors.values().sum();
        write!(f, "  errors:       {total}")?;
        if total > 0 {
            let kinds: Vec<String> = self
                .errors
                .iter()
                .map(|(k, n)| format!("{k} {n}"))
                .collect();
            write!(f, " ({})", kinds.join(", "))?;
        }
        writeln!(f)?;
        writeln!(f, "  fixes:        {}", self.fixes)?;
        write!(f, "  trusted:      {}", self.trusted)?;
        if let (Some(a), Some(b)) = (&self.first_trusted, &self.last_trusted) {
            write!(f, " (first {a}, last {b})")?;
        }
        writeln!(f)?;
        if !self.rejected.is_empty() {
            let kinds: Vec<String> = self
                .rejected
                .iter()
                .map(|(k, n)| format!("{k} {n}"))
                .collect();
            writeln!(f, "  not trusted:  {}", kinds.join(", "))?;
        }
        if let Some([lo, hi]) = self.variation_deg {
            let range = if lo == hi {
                east_west(lo)
            } else {
                format!("{} to {}", east_west(lo), east_west(hi))
            };
            writeln!(
                f,
                "  variation:    {range} (RMC, in {} of {} fixes)",
                self.variation_fixes, self.fixes
            )?;
        }
        write!(f, "  max rate:     {} Hz", self.max_rate_hz)
    }
}

/// A magnetic variation as NMEA writes it: `2.6° W` for −2.6.
fn east_west(deg: f64) -> String {
    let side = if deg < 0.0 { 'W' } else { 'E' };
    format!("{:.1}° {side}", deg.abs())
}

/// The longest line read from a log, bytes. A sentence is at most 82; receivers that mix in
/// binary messages (UBX) break "lines" often, as their bytes hold newlines. A line longer
/// than this is not a log (or a file that never ends, like `/dev/zero`): it ends the replay
/// with an error instead of being read whole.
pub const MAX_LOG_LINE: u64 = 1024 * 1024;

/// Replays one log file through the ingestion of the GPS actor, streaming: the file is never
/// held whole. A directory or device is refused by name.
pub fn check_file(path: &Path, config: &Config) -> Result<NmeaSummary, GpsError> {
    check_file_with(path, config, |_| {})
}

/// As [`check_file`], with each counted fix (see [`LogCheck::feed`]) passed to `on_fix`.
pub fn check_file_with(
    path: &Path,
    config: &Config,
    on_fix: impl FnMut(&GpsFix),
) -> Result<NmeaSummary, GpsError> {
    let file = scout_types::limited::open_file(path, "NMEA log")?;
    check_reader_with(&path.display().to_string(), file, &config.gps, on_fix)
}

/// Replays a log held in memory.
pub fn check_bytes(name: &str, bytes: &[u8], params: &GpsParams) -> NmeaSummary {
    let mut check = LogCheck::new(name, params);
    // Fed whole, not in chunks: a line of a log in memory is as long as it is.
    check.lines.add(bytes);
    let tally = &mut check.tally;
    check
        .ing
        .feed(bytes, check.stamp, |e| tally.event(e, &mut |_| {}));
    check.finish(|_| {})
}

/// Replays a log read from `input` in chunks; `name` names it in messages. Fails on a read
/// error or a line longer than [`MAX_LOG_LINE`].
pub fn check_reader(
    name: &str,
    input: impl std::io::Read,
    params: &GpsParams,
) -> Result<NmeaSummary, GpsError> {
    check_reader_with(name, input, params, |_| {})
}

/// As [`check_reader`], with each counted fix (see [`LogCheck::feed`]) passed to `on_fix`.
pub fn check_reader_with(
    name: &str,
    mut input: impl std::io::Read,
    params: &GpsParams,
    mut on_fix: impl FnMut(&GpsFix),
) -> Result<NmeaSummary, GpsError> {
    let mut check = LogCheck::new(name, params);
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        let n = match input.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(source) => {
                return Err(GpsError::Io {
                    path: name.to_owned(),
                    source,
                });
            }
        };
        check.feed(&buf[..n], &mut on_fix)?;
    }
    Ok(check.finish(on_fix))
}

/// One replay in progress, fed in chunks from anywhere (a file, gpsd): the core of `scout
/// nmea check`, the ingestion of the GPS actor plus the counting.
#[derive(Debug)]
pub struct LogCheck {
    name: String,
    ing: GpsIngest,
    tally: Tally,
    lines: LineCount,
    stamp: Stamp,
}

impl LogCheck {
    /// A replay named `name` (in the summary and in errors) with the acceptance rules of
    /// `params`.
    pub fn new(name: &str, params: &GpsParams) -> Self {
        Self {
            name: name.to_owned(),
            ing: GpsIngest::new(params),
            tally: Tally::default(),
            lines: LineCount::default(),
            // One stamp for the whole replay: acceptance runs on the receiver's UTC time, not
            // on arrival time, so a log replays the same at any speed, from a file or gpsd.
            stamp: Stamp::now(),
        }
    }

    /// Feeds the next bytes. Each fix counted (a UTC time not seen before, with a valid
    /// position) goes to `on_fix`, in order. Fails on a line longer than [`MAX_LOG_LINE`].
    pub fn feed(&mut self, chunk: &[u8], mut on_fix: impl FnMut(&GpsFix)) -> Result<(), GpsError> {
        if let Some(line) = self
            .lines
            .add(chunk)
            .filter(|_| self.lines.longest > MAX_LOG_LINE)
        {
            return Err(GpsError::Input(
                scout_types::limited::InputError::LineTooLong {
                    name: self.name.clone(),
                    line,
                    limit: MAX_LOG_LINE,
                },
            ));
        }
        let tally = &mut self.tally;
        self.ing
            .feed(chunk, self.stamp, |e| tally.event(e, &mut on_fix));
        Ok(())
    }

    /// Closes the last epoch (its fix, if counted, goes to `on_fix`) and sums up.
    pub fn finish(self, mut on_fix: impl FnMut(&GpsFix)) -> NmeaSummary {
        let Self {
            name,
            mut ing,
            mut tally,
            lines,
            stamp,
        } = self;
        ing.end_of_input(stamp, |e| tally.event(e, &mut on_fix));
        summary(&name, &ing, tally, &lines)
    }
}

fn summary(name: &str, ing: &GpsIngest, tally: Tally, lines: &LineCount) -> NmeaSummary {
    let health = ing.health();
    NmeaSummary {
        file: name.to_owned(),
        lines: lines.lines(),
        sentences: health.sentences,
        errors: health.errors.counts.clone(),
        ignored: ing.ignored(),
        fixes: tally.fixes,
        trusted: tally.trusted,
        max_rate_hz: f64::from(tally.max_per_second),
        first_trusted: tally.first_trusted.map(hms),
        last_trusted: tally.last_trusted.map(hms),
        rejected: health.rejected.counts.clone(),
        variation_fixes: tally.variation_fixes,
        variation_deg: tally.variation_deg,
    }
}

/// Lines of a stream read in chunks, and the longest seen so far.
#[derive(Debug, Default)]
struct LineCount {
    newlines: u64,
    /// Bytes since the last newline.
    open: u64,
    longest: u64,
}

impl LineCount {
    /// Counts a chunk; returns the 1-based number of the line that is now the longest, if the
    /// longest grew.
    fn add(&mut self, chunk: &[u8]) -> Option<u64> {
        let before = self.longest;
        let mut at = self.newlines + 1;
        for part in chunk.split_inclusive(|&b| b == b'\n') {
            let ends = part.last() == Some(&b'\n');
            let len = self.open + part.len() as u64 - u64::from(ends);
            if len > self.longest {
                self.longest = len;
                at = self.newlines + 1;
            }
            if ends {
                self.newlines += 1;
                self.open = 0;
            } else {
                self.open = len;
            }
        }
        (self.longest > before).then_some(at)
    }

    /// `\n`-terminated lines, plus a last unterminated one.
    fn lines(&self) -> u64 {
        self.newlines + u64::from(self.open > 0)
    }
}

/// Counts fixes as distinct UTC times: a log that repeats its epochs (a receiver replaying
/// them, or a file joined to itself) counts each time once, wherever it recurs.
#[derive(Debug, Default)]
struct Tally {
    fixes: u64,
    trusted: u64,
    /// The times counted so far.
    times: TimesOfDay,
    /// Distinct times per whole UTC second.
    per_second: HashMap<i64, u32>,
    max_per_second: u32,
    first_trusted: Option<f64>,
    last_trusted: Option<f64>,
    variation_fixes: u64,
    variation_deg: Option<[f64; 2]>,
}

/// A set of UTC times of day at centisecond resolution (no receiver gives two fixes within
/// 10 ms), as bits: at most 1.1 MB whatever the length of the log, where a set of the times
/// themselves grew with every distinct one. Pages of one hour are allocated when first used.
#[derive(Debug, Default)]
struct TimesOfDay {
    pages: Vec<Option<Box<[u64]>>>,
}

/// Centiseconds per page (one hour).
const PAGE_CS: usize = 360_000;

impl TimesOfDay {
    /// Adds `t` (seconds of the UTC day, up to 86,401 for a leap second); `false` if it was
    /// there already, or is not a time of day.
    fn insert(&mut self, t: f64) -> bool {
        let cs = (t * 100.0).round();
        if !(0.0..8_640_100.0).contains(&cs) {
            return false;
        }
        let cs = cs as usize;
        let (page, bit) = (cs / PAGE_CS, cs % PAGE_CS);
        if self.pages.len() <= page {
            self.pages.resize_with(page + 1, || None);
        }
        let words = self.pages[page]
            .get_or_insert_with(|| vec![0u64; PAGE_CS.div_ceil(64)].into_boxed_slice());
        let (word, mask) = (bit / 64, 1u64 << (bit % 64));
        let fresh = words[word] & mask == 0;
        words[word] |= mask;
        fresh
    }
}

impl Tally {
    fn event(&mut self, e: IngestEvent<'_>, on_fix: &mut impl FnMut(&GpsFix)) {
        let IngestEvent::Fix { fix, flags, .. } = e else {
            return;
        };
        let Some(t) = fix.utc_time_s else { return };
        if !flags.valid_position || !self.times.insert(t) {
            return;
        }
        self.fixes += 1;
        on_fix(fix);
        let in_second = self.per_second.entry(t.floor() as i64).or_default();
        *in_second += 1;
        self.max_per_second = self.max_per_second.max(*in_second);
        if let Some(v) = fix.magnetic_variation_deg {
            self.variation_fixes += 1;
            let [lo, hi] = self.variation_deg.get_or_insert([v, v]);
            *lo = lo.min(v);
            *hi = hi.max(v);
        }
        if fix.trusted {
            self.trusted += 1;
            self.first_trusted.get_or_insert(t);
            self.last_trusted = Some(t);
        }
    }
}

/// Output of `scout nav goal`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GoalReport {
    /// Clockwise from true north, [0, 360).
    pub bearing_deg: f64,
    pub distance_m: f64,
    /// Goal direction in the robot frame, counter-clockwise positive (right is negative),
    /// (−180, 180].
    pub relative_deg: f64,
}

/// Bearing, distance and robot-relative direction from `from` to `to` for a compass reading
/// `heading_deg` (magnetic), with the configured declination (`GpsParams::declination`
/// without a receiver), `gps.mount_offset_deg` and `gps.geodesy` of the config: the same
/// computation as the navigator's.
pub fn goal(from: GeoPoint, to: GeoPoint, heading_deg: f64, config: &Config) -> GoalReport {
    let p = &config.gps;
    let bd = geodesy::inverse(from, to, p.geodesy);
    let heading = true_heading_deg(heading_deg, p.declination(None), p.mount_offset_deg);
    GoalReport {
        bearing_deg: bd.bearing_deg,
        distance_m: bd.distance_m,
        relative_deg: bearing_to_robot_rad(bd.bearing_deg, heading).to_degrees(),
    }
}

/// Parses `LAT,LON` in decimal degrees.
pub fn parse_point(s: &str) -> Result<GeoPoint, String> {
    let (lat, lon) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: expected LAT,LON in decimal degrees"))?;
    let lat: f64 = lat
        .trim()
        .parse()
        .map_err(|_| format!("{s:?}: latitude {lat:?} is not a number"))?;
    let lon: f64 = lon
        .trim()
        .parse()
        .map_err(|_| format!("{s:?}: longitude {lon:?} is not a number"))?;
    GeoPoint::new(lat, lon)
        .ok_or_else(|| format!("{s:?}: latitude must be in [-90, 90] and longitude in [-180, 180]"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOG: &str = "$GPGGA,120000.00,5100.0000,N,00700.0000,E,1,08,0.9,100.0,M,47.0,M,,*4C\n\
                       junk line\n\
                       $GPGGA,120001.00,5100.0000,N,00700.0000,E,1,08,0.9,100.0,M,47.0,M,,*4D";

    /// Hands out `n` bytes per read, as a slow pipe would.
    struct Trickle<'a>(&'a [u8], usize);

    impl std::io::Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = self.1.min(self.0.len()).min(buf.len());
            buf[..n].copy_from_slice(&self.0[..n]);
            self.0 = &self.0[n..];
            Ok(n)
        }
    }

    #[test]
    fn times_of_day_are_counted_once_in_fixed_memory() {
        let mut t = TimesOfDay::default();
        assert!(t.insert(0.0));
        assert!(!t.insert(0.0));
        assert!(t.insert(0.1));
        assert!(t.insert(43_200.55));
        assert!(!t.insert(43_200.55));
        // The leap second 23:59:60.5 is a time of day; a negative one or a second day is not.
        assert!(t.insert(86_400.5));
        assert!(!t.insert(-1.0));
        assert!(!t.insert(90_000.0));
        // Three pages (hours 0, 12 and 24) of 45 kB, however many times are added.
        assert_eq!(t.pages.iter().flatten().count(), 3);
        for i in 0..100_000 {
            t.insert(f64::from(i) * 0.01);
        }
        assert_eq!(t.pages.iter().flatten().count(), 3);
    }

    #[test]
    fn streaming_in_small_reads_gives_the_summary_of_the_whole() {
        let whole = check_bytes("x.log", LOG.as_bytes(), &GpsParams::default());
        assert_eq!(whole.lines, 3);
        for step in [1, 7, 64] {
            let streamed = check_reader(
                "x.log",
                Trickle(LOG.as_bytes(), step),
                &GpsParams::default(),
            )
            .unwrap();
            assert_eq!(streamed, whole, "reads of {step} bytes");
        }
    }

    #[test]
    fn a_line_that_never_ends_is_refused_after_the_limit() {
        let endless = std::io::Read::take(std::io::repeat(b'x'), 64 * MAX_LOG_LINE);
        let e = check_reader("zero.log", endless, &GpsParams::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "zero.log:1: a line longer than 1 MiB without a newline; is this a text file of lines?"
        );
    }

    #[test]
    fn a_directory_is_refused_by_name() {
        let dir = std::env::temp_dir();
        let e = check_file(&dir, &Config::default())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!("NMEA log {}: is a directory, not a file", dir.display())
        );
    }

    #[test]
    fn goal_report_conventions() {
        let mut config = Config::default();
        let from = GeoPoint::new(51.0, 7.0).unwrap();
        let to = geodesy::offset(from, 100.0, 0.0);
        // Facing magnetic north with 0 declination: the goal due east is 90° to the right.
        let r = goal(from, to, 0.0, &config);
        // (The geodesic starts a hair north of east: 6e-4° over 100 m at 51°N.)
        assert!((r.bearing_deg - 90.0).abs() < 1e-3);
        assert!((r.distance_m - 100.0).abs() < 0.01);
        assert!((r.relative_deg + r.bearing_deg).abs() < 1e-9);
        // Declination 90° east: the compass's north is true east, the goal is ahead.
        config.gps.declination_deg = 90.0;
        assert!(goal(from, to, 0.0, &config).relative_deg.abs() < 1e-3);
        // Behind is +180, never −180.
        config.gps.declination_deg = 0.0;
        config.gps.geodesy = scout_types::config::Geodesy::Plane;
        assert_eq!(goal(from, to, 270.0, &config).relative_deg, 180.0);
    }

    #[test]
    fn points() {
        assert_eq!(
            parse_point("51.5, -0.1").unwrap(),
            GeoPoint {
                lat_deg: 51.5,
                lon_deg: -0.1
            }
        );
        assert!(parse_point("91,0").is_err());
        assert!(parse_point("51.5").is_err());
        assert!(parse_point("x,1").unwrap_err().contains("latitude"));
    }

    #[test]
    fn summary_counts_distinct_epochs_and_rate() {
        let mut log = String::from("# comment\n");
        for i in 0..40 {
            let t = 36000.0 + f64::from(i) * 0.1;
            let (h, m, s) = ((t / 3600.0) as u32, (t / 60.0) as u32 % 60, t % 60.0);
            let body = format!(
                "GNGGA,{h:02}{m:02}{s:05.2},5100.0000,N,00700.0000,E,4,12,0.7,60.0,M,47.0,M,1.0,0001"
            );
            let cs = body.bytes().fold(0u8, |c, b| c ^ b);
            log += &format!("${body}*{cs:02X}\r\n");
        }
        // A good checksum on a malformed GGA, and a bad checksum.
        log += "$GNGGA,garbage*11\r\n$GNGGA,garbage*12\r\n";
        let s = check_bytes("x.log", log.as_bytes(), &GpsParams::default());
        assert_eq!(s.lines, 43);
        assert_eq!(s.sentences, 40);
        assert_eq!(s.fixes, 40);
        assert_eq!(s.max_rate_hz, 10.0);
        // trust_after_s = 3 at 10 Hz: epochs 30..39 are trusted.
        assert_eq!(s.trusted, 10);
        assert_eq!(s.first_trusted.as_deref(), Some("10:00:03.00"));
        assert_eq!(s.last_trusted.as_deref(), Some("10:00:03.90"));
        assert_eq!(s.errors.get("checksum"), Some(&1));
        assert_eq!(s.errors.get("parse"), Some(&1));
        let json = serde_json::to_value(&s).unwrap();
        for key in [
            "file",
            "lines",
            "sentences",
            "errors",
            "fixes",
            "trusted",
            "max_rate_hz",
        ] {
            assert!(json.get(key).is_some(), "{key}");
        }
        assert!(s.to_string().contains("checksum 1"));
    }
}
