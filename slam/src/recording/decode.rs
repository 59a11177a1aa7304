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
}
