//! A container's messages as the mapper's scans: topic choice, odometry and the laser's
//! mounting looked up at each scan's stamp, the checks on stamps.
use std::path::Path;

use nalgebra::Isometry3;

use super::*;
use crate::LaserScan;

/// [`read_recording`] on a container already read.
pub(super) fn recording_from(
    path: &Path,
    format: Format,
    container: Container,
    opts: &RecordingOptions,
) -> Result<Recording, RecordingError> {
    let cx = TopicList {
        path,
        topics: &container.topics,
    };
    let scan_topic = cx.scan_topic(opts)?;
    let odom_topic = cx.odom_topic(opts)?;
    let mut warnings: Vec<String> = container
        .truncated
        .iter()
        .map(|t| format!("truncated: {t}; mapping what it holds"))
        .collect();
    let wire = container.wire;

    let mut scans_raw = Vec::new();
    let mut odom_msgs = Vec::new();
    let mut tf = TfBuffer::default();
    let mut messages = container.messages;
    messages.sort_by_key(|m| m.log_time_ns);
    for (i, m) in messages.iter().enumerate() {
        let ty = cx.type_of(&m.topic);
        let bad = |e: String| {
            cx.message_error(
                &m.topic,
                format!(
                    "message {i} (log time {:.6} s): {e}",
                    m.log_time_ns as f64 * 1e-9
                ),
            )
        };
        if m.topic == scan_topic {
            let mut s = decode::laser_scan(&m.data, wire).map_err(bad)?;
            if s.header.stamp == 0.0 {
                s.header.stamp = m.log_time_ns as f64 * 1e-9;
            }
            scans_raw.push(s);
        } else if Some(&m.topic) == odom_topic.as_ref() {
            odom_msgs.push(decode::odometry(&m.data, wire).map_err(bad)?);
        } else if ty == TF_MESSAGE {
            let fixed = m.topic.ends_with("tf_static");
            for t in decode::tf_message(&m.data, wire).map_err(bad)? {
                tf.add(
                    &t.header.frame_id,
                    &t.child_frame_id,
                    t.header.stamp,
                    t.transform,
                    fixed,
                );
            }
        }
    }
    tf.sort();
    if !tf.conflicts.is_empty() {
        warnings.push(format!(
            "frames with two parents (the later ignored): {}",
            tf.conflicts.join(", ")
        ));
    }
    check_monotonic(&cx, &scan_topic, scans_raw.iter().map(|s| s.header.stamp))?;

    let (odometry, odom_frame, base_frame, track) = match &odom_topic {
        Some(topic) => {
            check_monotonic(&cx, topic, odom_msgs.iter().map(|o| o.header.stamp))?;
            let first = odom_msgs
                .first()
                .ok_or_else(|| cx.message_error(topic, "holds no messages: no odometry".into()))?;
            let child = tf::frame(&first.child_frame_id).to_string();
            if let Some(b) = &opts.base_frame
                && tf::frame(b) != child
            {
                return Err(cx.message_error(
                    topic,
                    format!("its child_frame_id is {child:?}, not the --base-frame {b:?}"),
                ));
            }
            let track: tf::Series = odom_msgs.iter().map(|o| (o.header.stamp, o.pose)).collect();
            (
                OdometrySource::Topic(topic.clone()),
                tf::frame(&first.header.frame_id).to_string(),
                child,
                track,
            )
        }
        None => {
            let odom = opts
                .odom_frame
                .as_deref()
                .map_or("odom", tf::frame)
                .to_string();
            let base = opts
                .base_frame
                .as_deref()
                .map_or("base_link", tf::frame)
                .to_string();
            let track = tf.series(&odom, &base).cloned().ok_or_else(|| cx.message_error("/tf", format!(
                "no odometry: no nav_msgs/Odometry topic, and no transform {odom} → {base} (choose with --odom-topic, or --odom-frame and --base-frame)"
            )))?;
            check_monotonic(
                &cx,
                &format!("/tf ({odom} → {base})"),
                track.iter().map(|s| s.0),
            )?;
            (OdometrySource::Tf, odom, base, track)
        }
    };

    let Some(first_scan) = scans_raw.first() else {
        return Err(cx.message_error(&scan_topic, "holds no messages".into()));
    };
    let laser_frame = tf::frame(&first_scan.header.frame_id).to_string();
    let mount = tf.lookup(&base_frame, &laser_frame, first_scan.header.stamp).ok_or_else(|| cx.message_error(&scan_topic, format!(
        "no transform from {base_frame} to the scans' frame {laser_frame:?} in /tf_static or /tf (the laser's mounting)"
    )))?;
    let mut scans = Vec::with_capacity(scans_raw.len());
    let mut without_odom = 0;
    for (i, s) in scans_raw.iter().enumerate() {
        let Some(odom_from_base) = tf::interpolate(&track, s.header.stamp, ODOM_SLACK_S) else {
            without_odom += 1;
            continue;
        };
        let scan = to_scan(s, &(odom_from_base * mount))
            .map_err(|e| cx.message_error(&scan_topic, format!("message {i}: {e}")))?;
        scans.push(scan);
    }
    if scans.is_empty() {
        return Err(cx.message_error(
            &scan_topic,
            format!(
                "none of its {} scans lies within the odometry's time span ({:.3} – {:.3} s)",
                scans_raw.len(),
                track.first().map_or(0.0, |t| t.0),
                track.last().map_or(0.0, |t| t.0)
            ),
        ));
    }
    Ok(Recording {
        path: path.to_path_buf(),
        format,
        topics: container.topics,
        scan_topic,
        odometry,
        odom_frame,
        base_frame,
        laser_frame,
        base_from_laser: planar(&mount).0,
        scans,
        scans_without_odometry: without_odom,
        warnings,
    })
}

/// A decoded scan as a mapper record at pose `odom_from_laser`.
fn to_scan(s: &LaserScanMsg, odom_from_laser: &Isometry3<f64>) -> Result<LaserScan, String> {
    let inc = s.angle_increment as f64;
    if !(inc.is_finite() && inc != 0.0 && s.angle_min.is_finite()) {
        return Err(format!(
            "angle_min {} / angle_increment {}: expected finite numbers, a non-zero increment",
            s.angle_min, s.angle_increment
        ));
    }
    if s.ranges.len() < 2 {
        return Err(format!("{} ranges, expected at least 2", s.ranges.len()));
    }
    let (lo, hi) = (s.range_min, s.range_max);
    let ranges = s
        .ranges
        .iter()
        .map(|&r| {
            if r.is_finite() && r >= lo && r <= hi && r > 0.0 {
                r
            } else {
                f32::INFINITY
            }
        })
        .collect();
    let (pose, mirrored) = planar(odom_from_laser);
    let sign = if mirrored { -1.0 } else { 1.0 };
    Ok(LaserScan {
        ranges,
        angle_min: sign * s.angle_min as f64,
        angle_increment: sign * inc,
        range_max: if hi.is_finite() && hi > 0.0 {
            hi as f64 + 1e-3
        } else {
            f64::INFINITY
        },
        timestamp: s.header.stamp,
        odom: pose,
    })
}
