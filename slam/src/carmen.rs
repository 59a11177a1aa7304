//! CARMEN text logs (`.log`, `.clf`, plain or gzip): `FLASER`, `RLASER`, `ODOM`, `ROBOTLASER1`,
//! `RAWLASER1..4`. Other message types (`PARAM`, `NEFF`, `SYNC`, …) and `#` comments are skipped.
//!
//! Field layouts (whitespace separated, the last three fields are always
//! `ipc_timestamp ipc_hostname logger_timestamp`):
//! * `ODOM x y theta tv rv accel …`
//! * `FLASER|RLASER n r1..rn x y theta odom_x odom_y odom_theta …` — no FOV field: the beams span
//!   180° starting at −90° (`n` even → π/n per beam, `n` odd → π/(n−1)).
//! * `ROBOTLASER1 type start_angle fov angular_res max_range accuracy remission_mode n r1..rn
//!   m rem1..remm laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv fwd side turn …`
//! * `RAWLASERk type start_angle fov angular_res max_range accuracy remission_mode n r1..rn m
//!   rem1..remm …` — no pose: the scan takes the latest `ODOM` pose seen before it.
//!
//! The scan's `odom` is the *laser* pose of the line (CARMEN writes the laser pose first); logs
//! whose laser sits off the robot centre keep that offset in the pose, which SLAM does not need.
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use ogm::Pose2;

/// One planar laser scan. Beam `i` points at `angle_min + i·angle_increment` in the sensor frame.
#[derive(Clone, Debug, PartialEq)]
pub struct LaserScan {
    pub ranges: Vec<f32>,
    pub angle_min: f64,
    pub angle_increment: f64,
    /// Readings at or above this value are "no return" (Intel's 81.83 m); they may clear free
    /// space but never insert a hit.
    pub range_max: f64,
    /// Seconds (the log's `ipc_timestamp`).
    pub timestamp: f64,
    /// `world_from_sensor` from odometry (or whatever pose the log carries).
    pub odom: Pose2,
}

impl LaserScan {
    pub fn angle(&self, i: usize) -> f64 {
        self.angle_min + i as f64 * self.angle_increment
    }

    /// Whether beam reading `r` is a real return under a usable range window.
    pub fn is_return(&self, r: f32, min_range: f64, max_range: f64) -> bool {
        let r = r as f64;
        r.is_finite() && r > min_range && r < max_range.min(self.range_max - 1e-3)
    }
}

/// Where in the file something went wrong.
/// Reading this text format: the shared file error (I/O, or a line that does not parse).
pub type CarmenError = crate::FileError;

/// Reader options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReadOptions {
    /// `range_max` given to `FLASER`/`RLASER` scans, whose lines carry none. 81.83 m is Intel's
    /// "no return" value; any reading at or above it is treated as no return.
    pub flaser_range_max: f64,
    /// Keep rear-laser (`RLASER`) scans.
    pub rear_laser: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            flaser_range_max: 81.83,
            rear_laser: false,
        }
    }
}

/// What a log holds.
#[derive(Clone, Debug, Default)]
pub struct CarmenLog {
    pub scans: Vec<LaserScan>,
    /// `(timestamp, world_from_robot)` of every `ODOM` line.
    pub odometry: Vec<(f64, Pose2)>,
    /// Lines of message types this reader skips (PARAM, NEFF, …).
    pub skipped: usize,
}

/// Read a CARMEN log; gzip is recognised by its magic bytes.
pub fn read_log(path: &Path, opts: &ReadOptions) -> Result<CarmenLog, CarmenError> {
    let io = |source| CarmenError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut magic = [0u8; 2];
    let n = file.read(&mut magic).map_err(io)?;
    let file = std::fs::File::open(path).map_err(io)?;
    let reader: Box<dyn BufRead> = if n == 2 && magic == [0x1f, 0x8b] {
        Box::new(BufReader::new(flate2::read::MultiGzDecoder::new(file)))
    } else {
        Box::new(BufReader::new(file))
    };
    parse_log(reader, path, opts)
}

/// Parse CARMEN text from any reader; `path` only names the source in errors.
pub fn parse_log(
    reader: impl BufRead,
    path: &Path,
    opts: &ReadOptions,
) -> Result<CarmenLog, CarmenError> {
    let mut log = CarmenLog::default();
    let mut first_pose = None;
    for (i, line) in reader.lines().enumerate() {
        let lineno = i + 1;
        let line = line.map_err(|e| CarmenError::Line {
            path: path.to_path_buf(),
            line: lineno,
            message: format!("not readable text: {e}"),
        })?;
        let err = |message: String| CarmenError::Line {
            path: path.to_path_buf(),
            line: lineno,
            message,
        };
        let fields: Vec<&str> = line.split_whitespace().collect();
        let Some(&kind) = fields.first() else {
            continue;
        };
        if kind.starts_with('#') {
            continue;
        }
        let last_odom = log.odometry.last().map(|o| o.1).unwrap_or_default();
        match kind {
            "ODOM" => log.odometry.push(parse_odom(&fields).map_err(err)?),
            "FLASER" => log.scans.push(parse_flaser(&fields, opts).map_err(err)?),
            "RLASER" => {
                let scan = parse_flaser(&fields, opts).map_err(err)?;
                if opts.rear_laser {
                    log.scans.push(scan);
                }
            }
            "ROBOTLASER1" => log.scans.push(parse_robotlaser(&fields).map_err(err)?),
            "RAWLASER1" | "RAWLASER2" | "RAWLASER3" | "RAWLASER4" => log
                .scans
                .push(parse_rawlaser(&fields, last_odom).map_err(err)?),
            _ => log.skipped += 1,
        }
        if let Some(s) = log.scans.last().filter(|_| kind != "ODOM") {
            check_span(&mut first_pose, s.odom).map_err(err)?;
        }
    }
    Ok(log)
}

fn num(fields: &[&str], i: usize, what: &str) -> Result<f64, String> {
    let s = fields.get(i).ok_or_else(|| {
        format!(
            "{}: expected {what} at field {i}, but the line has only {} fields",
            fields[0],
            fields.len()
        )
    })?;
    let v: f64 = s.parse().map_err(|_| {
        format!(
            "{}: field {i} ({what}) is {s:?}, expected a number",
            fields[0]
        )
    })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!(
            "{}: field {i} ({what}) is {s:?}, expected a finite number",
            fields[0]
        ))
    }
}

/// The largest |coordinate| (metres) and |heading| (radians) a log's pose may have.
pub const MAX_COORD_M: f64 = 1e5;
pub const MAX_HEADING_RAD: f64 = 1e4;
/// The largest span (metres, in x and in y) of a log's scan poses: building and campus logs
/// span hundreds of metres; a pose kilometres away is a damaged line.
pub const MAX_SPAN_M: f64 = 5000.0;

/// A pose field: finite and within [`MAX_COORD_M`] (or [`MAX_HEADING_RAD`] for `theta`).
fn coord(fields: &[&str], i: usize, what: &str) -> Result<f64, String> {
    let v = num(fields, i, what)?;
    let bound = if what.ends_with("theta") {
        MAX_HEADING_RAD
    } else {
        MAX_COORD_M
    };
    if v.abs() > bound {
        return Err(format!(
            "{}: field {i} ({what}) is {v}, beyond the limit of ±{bound}",
            fields[0]
        ));
    }
    Ok(v)
}

fn pose(fields: &[&str], i: usize, names: [&str; 3]) -> Result<Pose2, String> {
    Ok(Pose2::new(
        coord(fields, i, names[0])?,
        coord(fields, i + 1, names[1])?,
        coord(fields, i + 2, names[2])?,
    ))
}

/// Refuse a scan pose farther than [`MAX_SPAN_M`] from the first one, naming its line.
fn check_span(first: &mut Option<Pose2>, p: Pose2) -> Result<(), String> {
    let f = *first.get_or_insert(p);
    let (dx, dy) = ((p.x - f.x).abs(), (p.y - f.y).abs());
    if dx > MAX_SPAN_M || dy > MAX_SPAN_M {
        return Err(format!(
            "pose ({}, {}) is {:.0} m from the log's first pose ({}, {}); the limit is {MAX_SPAN_M} m",
            p.x,
            p.y,
            dx.max(dy),
            f.x,
            f.y
        ));
    }
    Ok(())
}

/// `Ok` when a map covering every scan pose (plus `reach` metres around) at `resolution` stays
/// within [`ogm::MAX_CELLS`]; else why not, naming the log.
pub fn check_extent(
    scans: &[LaserScan],
    resolution: f64,
    reach: f64,
    path: &Path,
) -> Result<(), CarmenError> {
    let mut lo = (f64::INFINITY, f64::INFINITY);
    let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for s in scans {
        lo = (lo.0.min(s.odom.x), lo.1.min(s.odom.y));
        hi = (hi.0.max(s.odom.x), hi.1.max(s.odom.y));
    }
    if scans.is_empty() {
        return Ok(());
    }
    let w = (hi.0 - lo.0 + 2.0 * reach) / resolution;
    let h = (hi.1 - lo.1 + 2.0 * reach) / resolution;
    ogm::check_cells(w, h).map_err(|why| CarmenError::Line {
        path: path.to_path_buf(),
        line: 0,
        message: format!(
            "the scans span {:.1} × {:.1} m (+ {reach} m of range each side) at {resolution} m/cell: {why}",
            hi.0 - lo.0,
            hi.1 - lo.1
        ),
    })
}

fn count(fields: &[&str], i: usize, what: &str) -> Result<usize, String> {
    let v = num(fields, i, what)?;
    if v < 0.0 || v.fract() != 0.0 || v > 100_000.0 {
        return Err(format!(
            "{}: field {i} ({what}) is {v}, expected a beam count",
            fields[0]
        ));
    }
    Ok(v as usize)
}

fn need(fields: &[&str], n: usize, layout: &str) -> Result<(), String> {
    if fields.len() < n {
        Err(format!(
            "{}: expected at least {n} fields ({layout}), found {}",
            fields[0],
            fields.len()
        ))
    } else {
        Ok(())
    }
}

fn ranges(fields: &[&str], start: usize, n: usize) -> Result<Vec<f32>, String> {
    (start..start + n)
        .map(|i| num(fields, i, "range").map(|v| v as f32))
        .collect()
}

fn parse_odom(f: &[&str]) -> Result<(f64, Pose2), String> {
    need(f, 10, "x y theta tv rv accel ipc_ts host logger_ts")?;
    let pose = pose(f, 1, ["x", "y", "theta"])?;
    Ok((num(f, 7, "ipc_timestamp")?, pose))
}

fn parse_flaser(f: &[&str], opts: &ReadOptions) -> Result<LaserScan, String> {
    let n = count(f, 1, "beam count")?;
    need(
        f,
        n + 11,
        "n, n ranges, x y theta odom_x odom_y odom_theta ipc_ts host logger_ts",
    )?;
    if n < 2 {
        return Err(format!("{}: {n} beams, expected at least 2", f[0]));
    }
    let res = if n % 2 == 0 {
        std::f64::consts::PI / n as f64
    } else {
        std::f64::consts::PI / (n - 1) as f64
    };
    Ok(LaserScan {
        ranges: ranges(f, 2, n)?,
        angle_min: -std::f64::consts::FRAC_PI_2,
        angle_increment: res,
        range_max: opts.flaser_range_max,
        odom: pose(f, 2 + n, ["x", "y", "theta"])?,
        timestamp: num(f, 8 + n, "ipc_timestamp")?,
    })
}

/// The common head of ROBOTLASER1 / RAWLASERk: returns the scan (pose unset) and the index of the
/// first field after the remissions.
fn parse_laser_head(f: &[&str]) -> Result<(LaserScan, usize), String> {
    need(
        f,
        10,
        "type start_angle fov angular_res max_range accuracy remission_mode n …",
    )?;
    let start = num(f, 2, "start_angle")?;
    let res = num(f, 4, "angular_res")?;
    let max_range = num(f, 5, "max_range")?;
    let n = count(f, 8, "beam count")?;
    let m = count(f, 9 + n, "remission count")?;
    let scan = LaserScan {
        ranges: ranges(f, 9, n)?,
        angle_min: start,
        angle_increment: res,
        range_max: if max_range > 0.0 {
            max_range
        } else {
            f64::INFINITY
        },
        timestamp: 0.0,
        odom: Pose2::default(),
    };
    Ok((scan, 10 + n + m))
}

fn parse_robotlaser(f: &[&str]) -> Result<LaserScan, String> {
    let (mut scan, k) = parse_laser_head(f)?;
    need(
        f,
        k + 14,
        "… laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv fwd side turn ipc_ts host logger_ts",
    )?;
    scan.odom = pose(f, k, ["laser_x", "laser_y", "laser_theta"])?;
    scan.timestamp = num(f, k + 11, "ipc_timestamp")?;
    Ok(scan)
}

fn parse_rawlaser(f: &[&str], odom: Pose2) -> Result<LaserScan, String> {
    let (mut scan, k) = parse_laser_head(f)?;
    need(f, k + 3, "… ipc_ts host logger_ts")?;
    scan.odom = odom;
    scan.timestamp = num(f, k, "ipc_timestamp")?;
    Ok(scan)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn parse(text: &str) -> Result<CarmenLog, CarmenError> {
        parse_log(text.as_bytes(), Path::new("t.log"), &ReadOptions::default())
    }

    #[test]
    fn flaser_with_180_beams() {
        let mut line = String::from("FLASER 180");
        for i in 0..180 {
            line += &format!(" {}", 1.0 + i as f64 * 0.01);
        }
        line += " 0.6 -0.03 -0.35 0.6 -0.03 -0.35 32.9068 pippo 32.9068\n";
        let log = parse(&format!("# comment\nPARAM a 1 host 0\nNEFF 30\n{line}")).unwrap();
        assert_eq!(log.scans.len(), 1);
        assert_eq!(log.skipped, 2);
        let s = &log.scans[0];
        assert_eq!(s.ranges.len(), 180);
        assert!((s.ranges[179] - 2.79).abs() < 1e-6);
        assert!((s.angle_increment - 1f64.to_radians()).abs() < 1e-12);
        assert!((s.angle(90)).abs() < 1e-12);
        assert_eq!(s.odom, Pose2::new(0.6, -0.03, -0.35));
        assert_eq!(s.timestamp, 32.9068);
        assert!(s.is_return(25.0, 0.0, 80.0));
        assert!(!s.is_return(81.83, 0.0, 100.0), "max reading is no return");
    }

    #[test]
    fn flaser_361_beams_span_180_degrees() {
        let mut line = String::from("FLASER 361");
        line += &" 2.0".repeat(361);
        line += " 1 2 3 1 2 3 1.13486e+09 host 1.13486e+09";
        let log = parse(&line).unwrap();
        let s = &log.scans[0];
        assert!((s.angle(360) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(s.timestamp, 1.13486e9);
    }

    #[test]
    fn rlaser_kept_only_when_asked() {
        let line = "RLASER 4 1 2 3 4 0 0 3.0 0 0 3.0 7.5 h 7.5";
        assert_eq!(parse(line).unwrap().scans.len(), 0);
        let opts = ReadOptions {
            rear_laser: true,
            ..Default::default()
        };
        let log = parse_log(line.as_bytes(), Path::new("x"), &opts).unwrap();
        assert_eq!(log.scans[0].odom.yaw, 3.0);
        assert_eq!(log.scans[0].ranges, vec![1.0, 2.0, 3.0, 4.0]);
    }

    #[test]
    fn odom_and_rawlaser_takes_latest_odom() {
        let text = "ODOM 1 2 0.5 0 0 0 10.0 h 10.0\n\
                    ODOM 1.5 2 0.5 0.1 0 0 10.5 h 10.5\n\
                    RAWLASER1 0 -1.5 3.0 0.75 30 0.1 0 5 1 2 3 4 5 2 9 9 10.6 h 10.6\n";
        let log = parse(text).unwrap();
        assert_eq!(log.odometry.len(), 2);
        assert_eq!(log.odometry[1], (10.5, Pose2::new(1.5, 2.0, 0.5)));
        let s = &log.scans[0];
        assert_eq!(s.odom, Pose2::new(1.5, 2.0, 0.5));
        assert_eq!(s.timestamp, 10.6);
        assert_eq!(s.range_max, 30.0);
        assert!((s.angle(4) - (-1.5 + 4.0 * 0.75)).abs() < 1e-12);
    }

    #[test]
    fn robotlaser1_with_remissions() {
        let text = "ROBOTLASER1 0 -1.5708 3.14159 1.570795 30 0.1 0 3 1 30 2 2 0.5 0.6 \
                    -45.08 -10.98 1.54 -45.0 -10.9 1.5 0 0 0 0 0 123.25 hostname 123.3";
        let log = parse(text).unwrap();
        let s = &log.scans[0];
        assert_eq!(s.ranges, vec![1.0, 30.0, 2.0]);
        assert_eq!(s.odom, Pose2::new(-45.08, -10.98, 1.54));
        assert_eq!(s.timestamp, 123.25);
        assert!(!s.is_return(30.0, 0.0, 100.0));
    }

    #[test]
    fn malformed_lines_name_the_line_and_field() {
        let bad = [
            ("ODOM 1 2\n", 1, "expected at least 10 fields"),
            ("\nFLASER 3 1 2 x 0 0 0 0 0 0 1 h 1\n", 2, "field 4 (range)"),
            (
                "FLASER 5 1 2 3 0 0 0 0 0 0 1 h 1",
                1,
                "expected at least 16",
            ),
            ("FLASER -2 1 2", 1, "expected a beam count"),
            ("ODOM 1 2 nan 0 0 0 1 h 1", 1, "finite"),
            (
                "ROBOTLASER1 0 0 3 1 30 0 0 2 1 1 0 0 0 0 1 h 1",
                1,
                "expected at least 26",
            ),
            ("RAWLASER2 0 0 3 1 30 0 0 2 1 1", 1, "remission count"),
        ];
        for (text, line, what) in bad {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.starts_with(&format!("t.log:{line}:")), "{e}");
            assert!(e.contains(what), "{e} lacks {what}");
        }
    }

    #[test]
    fn gzip_is_detected() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.log.gz");
        let f = std::fs::File::create(&p).unwrap();
        let mut gz = flate2::write::GzEncoder::new(f, flate2::Compression::fast());
        gz.write_all(b"ODOM 1 2 3 0 0 0 4 h 4\n").unwrap();
        gz.finish().unwrap();
        let log = read_log(&p, &ReadOptions::default()).unwrap();
        assert_eq!(log.odometry, vec![(4.0, Pose2::new(1.0, 2.0, 3.0))]);
        let e = read_log(&dir.path().join("missing"), &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("missing"));
    }

    #[test]
    fn intel_gfs_log_if_present() {
        let p = Path::new("../../shared/data/real/carmen/intel.gfs.log");
        let p = if p.exists() {
            p.to_path_buf()
        } else {
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../shared/data/real/carmen/intel.gfs.log")
        };
        if !p.exists() {
            eprintln!("skipping: {} not found", p.display());
            return;
        }
        let log = read_log(&p, &ReadOptions::default()).unwrap();
        assert_eq!(log.scans.len(), 910);
        assert_eq!(log.odometry.len(), 14_541);
        assert!(log.scans.iter().all(|s| s.ranges.len() == 180));
    }
}
