//! Decoders for the few message types a 2-D mapper reads, in both wire formats:
//! * CDR (ROS 2): a 4-byte encapsulation header (`00 01` = little endian), primitives aligned to
//!   their size counted from the byte after that header, strings `u32` length *with* the NUL,
//!   `Header` = `stamp (i32 sec, u32 nanosec), frame_id`.
//! * ROS 1: little endian, no alignment, strings `u32` length without a NUL,
//!   `Header` = `seq u32, stamp (u32 sec, u32 nsec), frame_id`.
//!
//! Every length read from a message is checked against the bytes left, so a corrupt message is
//! an error, never a huge allocation.
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// Which serialization a payload uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wire {
    Cdr,
    Ros1,
}

/// `std_msgs/Header` without ROS 1's `seq`.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    /// Seconds.
    pub stamp: f64,
    pub frame_id: String,
}

/// `sensor_msgs/LaserScan` (intensities skipped).
#[derive(Clone, Debug, PartialEq)]
pub struct LaserScanMsg {
    pub header: Header,
    pub angle_min: f32,
    pub angle_max: f32,
    pub angle_increment: f32,
    pub time_increment: f32,
    pub scan_time: f32,
    pub range_min: f32,
    pub range_max: f32,
    pub ranges: Vec<f32>,
}

/// `nav_msgs/Odometry`: the pose part (`header.frame_id` from `child_frame_id`).
#[derive(Clone, Debug, PartialEq)]
pub struct OdometryMsg {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: Isometry3<f64>,
}

/// One `geometry_msgs/TransformStamped`: `parent_from_child`.
#[derive(Clone, Debug, PartialEq)]
pub struct TransformMsg {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Isometry3<f64>,
}

/// `sensor_msgs/PointCloud2` reduced to its finite x, y, z points (sensor frame).
#[derive(Clone, Debug, PartialEq)]
pub struct PointCloudMsg {
    pub header: Header,
    pub points: Vec<[f32; 3]>,
}

/// One `sensor_msgs/PointField`.
struct PointField {
    name: String,
    offset: u32,
    datatype: u8,
}

/// PointField datatypes FLOAT32 and FLOAT64.
const FLOAT32: u8 = 7;
const FLOAT64: u8 = 8;

/// A cursor over one payload.
pub struct Decoder<'a> {
    buf: &'a [u8],
    pos: usize,
    /// Where CDR alignment is counted from (after the encapsulation header).
    origin: usize,
    wire: Wire,
}

impl<'a> Decoder<'a> {
    pub fn new(buf: &'a [u8], wire: Wire) -> Result<Self, String> {
        let origin = match wire {
            Wire::Ros1 => 0,
            Wire::Cdr => {
                let head = buf
                    .get(..4)
                    .ok_or_else(|| format!("{} bytes, shorter than the CDR header", buf.len()))?;
                if head[..2] != [0, 1] {
                    return Err(format!(
                        "CDR encapsulation {:02x} {:02x}, expected 00 01 (little-endian CDR)",
                        head[0], head[1]
                    ));
                }
                4
            }
        };
        Ok(Decoder {
            buf,
            pos: origin,
            origin,
            wire,
        })
    }

    fn align(&mut self, n: usize) {
        if self.wire == Wire::Cdr {
            let rel = self.pos - self.origin;
            self.pos += (n - rel % n) % n;
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        let Some(end) = end else {
            return Err(format!(
                "message ends at byte {} while reading {what} ({n} bytes at {})",
                self.buf.len(),
                self.pos
            ));
        };
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        self.align(N);
        let s = self.take(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    pub fn u8(&mut self, what: &str) -> Result<u8, String> {
        self.array::<1>(what).map(|[b]| b)
    }

    pub fn u32(&mut self, what: &str) -> Result<u32, String> {
        self.array::<4>(what).map(u32::from_le_bytes)
    }

    pub fn i32(&mut self, what: &str) -> Result<i32, String> {
        self.array::<4>(what).map(i32::from_le_bytes)
    }

    pub fn f32(&mut self, what: &str) -> Result<f32, String> {
        self.array::<4>(what).map(f32::from_le_bytes)
    }

    pub fn f64(&mut self, what: &str) -> Result<f64, String> {
        self.array::<8>(what).map(f64::from_le_bytes)
    }

    /// A sequence length, bounded by the bytes left (each item takes at least `item_bytes`).
    fn seq_len(&mut self, what: &str, item_bytes: usize) -> Result<usize, String> {
        let n = self.u32(what)? as usize;
        let left = self.buf.len() - self.pos;
        if n.saturating_mul(item_bytes.max(1)) > left {
            return Err(format!(
                "{what} claims {n} items but only {left} bytes are left"
            ));
        }
        Ok(n)
    }

    pub fn string(&mut self, what: &str) -> Result<String, String> {
        let n = self.seq_len(what, 1)?;
        let mut bytes = self.take(n, what)?;
        if self.wire == Wire::Cdr {
            // The length counts the terminating NUL.
            match bytes.split_last() {
                Some((&0, rest)) => bytes = rest,
                _ if n == 0 => {}
                _ => return Err(format!("{what}: CDR string without its terminating NUL")),
            }
        }
        String::from_utf8(bytes.to_vec()).map_err(|_| format!("{what} is not UTF-8"))
    }

    pub fn f32_seq(&mut self, what: &str) -> Result<Vec<f32>, String> {
        let n = self.seq_len(what, 4)?;
        if n > 0 {
            self.align(4);
        }
        let bytes = self.take(n * 4, what)?;
        Ok(bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    pub fn header(&mut self) -> Result<Header, String> {
        let (sec, nsec) = match self.wire {
            Wire::Ros1 => {
                self.u32("header.seq")?;
                (
                    self.u32("header.stamp.sec")? as f64,
                    self.u32("header.stamp.nsec")?,
                )
            }
            Wire::Cdr => (
                self.i32("header.stamp.sec")? as f64,
                self.u32("header.stamp.nanosec")?,
            ),
        };
        Ok(Header {
            stamp: sec + nsec as f64 * 1e-9,
            frame_id: self.string("header.frame_id")?,
        })
    }

    /// `Point`/`Vector3` then `Quaternion` (all f64) as `parent_from_child`.
    fn isometry(&mut self, what: &str) -> Result<Isometry3<f64>, String> {
        let t = [self.f64(what)?, self.f64(what)?, self.f64(what)?];
        let (x, y, z, w) = (
            self.f64(what)?,
            self.f64(what)?,
            self.f64(what)?,
            self.f64(what)?,
        );
        let q = Quaternion::new(w, x, y, z);
        let norm = q.norm();
        if !(norm.is_finite() && norm > 1e-6) || t.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "{what}: not a rigid transform (translation {t:?}, quaternion xyzw {x} {y} {z} {w})"
            ));
        }
        Ok(Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_quaternion(q),
        ))
    }
}

pub fn laser_scan(data: &[u8], wire: Wire) -> Result<LaserScanMsg, String> {
    let mut d = Decoder::new(data, wire)?;
    Ok(LaserScanMsg {
        header: d.header()?,
        angle_min: d.f32("angle_min")?,
        angle_max: d.f32("angle_max")?,
        angle_increment: d.f32("angle_increment")?,
        time_increment: d.f32("time_increment")?,
        scan_time: d.f32("scan_time")?,
        range_min: d.f32("range_min")?,
        range_max: d.f32("range_max")?,
        ranges: d.f32_seq("ranges")?,
    })
}

pub fn odometry(data: &[u8], wire: Wire) -> Result<OdometryMsg, String> {
    let mut d = Decoder::new(data, wire)?;
    Ok(OdometryMsg {
        header: d.header()?,
        child_frame_id: d.string("child_frame_id")?,
        pose: d.isometry("pose.pose")?,
    })
}

pub fn tf_message(data: &[u8], wire: Wire) -> Result<Vec<TransformMsg>, String> {
    let mut d = Decoder::new(data, wire)?;
    // Each TransformStamped takes at least 4 + 8 + 4 + 4 + 56 bytes.
    let n = d.seq_len("transforms", 76)?;
    (0..n)
        .map(|_| {
            Ok(TransformMsg {
                header: d.header()?,
                child_frame_id: d.string("child_frame_id")?,
                transform: d.isometry("transform")?,
            })
        })
        .collect()
}

pub fn point_cloud2(data: &[u8], wire: Wire) -> Result<PointCloudMsg, String> {
    let mut d = Decoder::new(data, wire)?;
    let header = d.header()?;
    let (height, width) = (d.u32("height")? as usize, d.u32("width")? as usize);
    // name (≥ 4), offset, datatype, count: at least 13 bytes each.
    let n = d.seq_len("fields", 13)?;
    let fields = (0..n)
        .map(|_| {
            let f = PointField {
                name: d.string("fields.name")?,
                offset: d.u32("fields.offset")?,
                datatype: d.u8("fields.datatype")?,
            };
            d.u32("fields.count")?;
            Ok(f)
        })
        .collect::<Result<Vec<_>, String>>()?;
    let big_endian = d.u8("is_bigendian")? != 0;
    let (point_step, row_step) = (d.u32("point_step")? as usize, d.u32("row_step")? as usize);
    let len = d.seq_len("data", 1)?;
    let bytes = d.take(len, "data")?;
    let axis = |name: &str| {
        let f = fields
            .iter()
            .find(|f| f.name == name)
            .ok_or_else(|| format!("no field {name:?} (fields: {})", field_names(&fields)))?;
        let size = match f.datatype {
            FLOAT32 => 4,
            FLOAT64 => 8,
            t => {
                return Err(format!(
                    "field {name:?} has datatype {t}, expected FLOAT32 (7) or FLOAT64 (8)"
                ));
            }
        };
        if f.offset as usize + size > point_step {
            return Err(format!(
                "field {name:?} at offset {} overruns point_step {point_step}",
                f.offset
            ));
        }
        Ok((f.offset as usize, f.datatype))
    };
    let xyz = [axis("x")?, axis("y")?, axis("z")?];
    if width > 0 && row_step < width.saturating_mul(point_step) {
        return Err(format!(
            "row_step {row_step} is less than width {width} × point_step {point_step}"
        ));
    }
    if height.saturating_mul(row_step) > bytes.len() {
        return Err(format!(
            "height {height} × row_step {row_step} is more than the {} data bytes",
            bytes.len()
        ));
    }
    let read = |at: usize, (off, ty): (usize, u8)| -> f32 {
        let p = at + off;
        match (ty, big_endian) {
            (FLOAT32, false) => {
                f32::from_le_bytes([bytes[p], bytes[p + 1], bytes[p + 2], bytes[p + 3]])
            }
            (FLOAT32, true) => {
                f32::from_be_bytes([bytes[p], bytes[p + 1], bytes[p + 2], bytes[p + 3]])
            }
            (_, false) => f64::from_le_bytes(bytes[p..p + 8].try_into().unwrap_or([0; 8])) as f32,
            (_, true) => f64::from_be_bytes(bytes[p..p + 8].try_into().unwrap_or([0; 8])) as f32,
        }
    };
    let mut points = Vec::with_capacity(height * width);
    for r in 0..height {
        for c in 0..width {
            let at = r * row_step + c * point_step;
            let p = xyz.map(|f| read(at, f));
            if p.iter().all(|v| v.is_finite()) {
                points.push(p);
            }
        }
    }
    Ok(PointCloudMsg { header, points })
}

fn field_names(fields: &[PointField]) -> String {
    let v: Vec<&str> = fields.iter().map(|f| f.name.as_str()).collect();
    v.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncated_and_lying_lengths_are_errors() {
        let mut b = vec![0, 1, 0, 0];
        b.extend_from_slice(&[1, 0, 0, 0, 2, 0, 0, 0]); // stamp
        b.extend_from_slice(&u32::MAX.to_le_bytes()); // frame_id length
        let e = laser_scan(&b, Wire::Cdr).unwrap_err();
        assert!(e.contains("header.frame_id claims 4294967295"), "{e}");
        let e = laser_scan(&b[..6], Wire::Cdr).unwrap_err();
        assert!(e.contains("header.stamp.sec"), "{e}");
        let e = laser_scan(&[0, 0, 0, 0, 1, 2, 3, 4], Wire::Cdr).unwrap_err();
        assert!(e.contains("expected 00 01"), "{e}");
    }

    #[test]
    fn ros1_header_has_seq_and_no_nul() {
        let mut b = Vec::new();
        b.extend_from_slice(&7u32.to_le_bytes());
        b.extend_from_slice(&10u32.to_le_bytes());
        b.extend_from_slice(&500_000_000u32.to_le_bytes());
        b.extend_from_slice(&4u32.to_le_bytes());
        b.extend_from_slice(b"odom");
        let h = Decoder::new(&b, Wire::Ros1).unwrap().header().unwrap();
        assert_eq!(h.stamp, 10.5);
        assert_eq!(h.frame_id, "odom");
    }

    /// A PointCloud2 payload in either wire format: fields x, y, z (f32 at 0, 4, 8) and
    /// intensity, 16-byte points, `rows` × `cols`.
    fn cloud_bytes(wire: Wire, rows: u32, cols: u32, points: &[[f32; 4]]) -> Vec<u8> {
        let mut b: Vec<u8> = match wire {
            Wire::Cdr => vec![0, 1, 0, 0],
            Wire::Ros1 => 0u32.to_le_bytes().to_vec(),
        };
        let origin = if wire == Wire::Cdr { 4 } else { 0 };
        let align = |b: &mut Vec<u8>, n: usize| {
            while wire == Wire::Cdr && !(b.len() - origin).is_multiple_of(n) {
                b.push(0);
            }
        };
        let u32 = |b: &mut Vec<u8>, v: u32| {
            align(b, 4);
            b.extend_from_slice(&v.to_le_bytes());
        };
        let string = |b: &mut Vec<u8>, s: &str| {
            let nul = (wire == Wire::Cdr) as u32;
            u32(b, s.len() as u32 + nul);
            b.extend_from_slice(s.as_bytes());
            if nul == 1 {
                b.push(0);
            }
        };
        u32(&mut b, 12); // stamp sec
        u32(&mut b, 250_000_000);
        string(&mut b, "velodyne");
        u32(&mut b, rows);
        u32(&mut b, cols);
        u32(&mut b, 4);
        for (k, name) in ["x", "y", "z", "intensity"].iter().enumerate() {
            string(&mut b, name);
            u32(&mut b, 4 * k as u32);
            b.push(FLOAT32);
            u32(&mut b, 1);
        }
        b.push(0); // little endian
        u32(&mut b, 16);
        u32(&mut b, 16 * cols);
        u32(&mut b, 16 * points.len() as u32);
        for p in points {
            for v in p {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        b.push(1); // is_dense
        b
    }

    #[test]
    fn point_cloud2_gives_its_finite_points_in_both_wires() {
        let pts = [
            [1.0, 2.0, 3.0, 9.0],
            [f32::NAN, 0.0, 0.0, 9.0],
            [-4.5, 0.25, -1.0, 9.0],
            [7.0, 8.0, 9.0, 9.0],
        ];
        for wire in [Wire::Cdr, Wire::Ros1] {
            let c = point_cloud2(&cloud_bytes(wire, 2, 2, &pts), wire).unwrap();
            assert_eq!(c.header.frame_id, "velodyne");
            assert_eq!(c.header.stamp, 12.25);
            assert_eq!(
                c.points,
                vec![[1.0, 2.0, 3.0], [-4.5, 0.25, -1.0], [7.0, 8.0, 9.0]]
            );
        }
    }

    #[test]
    fn point_cloud2_sizes_are_checked_against_its_bytes() {
        let pts = [[1.0, 2.0, 3.0, 0.0]; 2];
        // Claims 1,000 rows of 2 points: more than the data holds.
        let e = point_cloud2(&cloud_bytes(Wire::Cdr, 1000, 2, &pts), Wire::Cdr).unwrap_err();
        assert!(e.contains("height 1000") && e.contains("data bytes"), "{e}");
        let b = cloud_bytes(Wire::Ros1, 1, 2, &pts);
        let e = point_cloud2(&b[..b.len() - 10], Wire::Ros1).unwrap_err();
        assert!(e.contains("data"), "{e}");
        // A cloud without z.
        let b = cloud_bytes(Wire::Ros1, 1, 2, &pts);
        let z_at = b.windows(5).position(|w| w == [1, 0, 0, 0, b'z']).unwrap();
        let mut renamed = b.clone();
        renamed[z_at + 4] = b'w';
        let e = point_cloud2(&renamed, Wire::Ros1).unwrap_err();
        assert!(
            e.contains("no field \"z\"") && e.contains("x, y, w, intensity"),
            "{e}"
        );
    }
}
