//! Decoding of the wire messages (prost, generated from pose.proto and status.proto) into the
//! fixed-size C structs. No unit or frame conversion happens here: the wire is already metres,
//! right-handed; the engine wrappers convert to their own frames.

use prost::Message;

use crate::proto::{BridgeStatus, HandPose, HandPoseFrame};
use crate::types::*;

/// Why a payload was not turned into a frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// The bytes are not a message of the expected type.
    Malformed(String),
    /// The message carries a schema version newer than HB_SCHEMA_VERSION.
    Incompatible(u32),
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DecodeError::Malformed(why) => write!(f, "malformed message: {why}"),
            DecodeError::Incompatible(v) => write!(
                f,
                "wire schema version {v} is newer than this client's {HB_SCHEMA_VERSION}; \
                 update the handbridge client"
            ),
        }
    }
}

/// A missing version (0, as proto3 decodes an absent field) is malformed, a newer one incompatible.
fn check_version(version: u32) -> Result<(), DecodeError> {
    match version {
        0 => Err(DecodeError::Malformed("schema_version missing".into())),
        v if v > HB_SCHEMA_VERSION => Err(DecodeError::Incompatible(v)),
        _ => Ok(()),
    }
}

/// Decodes a HandPoseFrame payload into `out` (overwritten whole).
pub fn decode_pose_frame(payload: &[u8], out: &mut hb_pose_frame) -> Result<(), DecodeError> {
    let msg = HandPoseFrame::decode(payload).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    check_version(msg.schema_version)?;
    fill_pose_frame(&msg, out);
    Ok(())
}

/// Copies a decoded frame into the C struct; lists longer than the fixed capacities are cut.
pub fn fill_pose_frame(msg: &HandPoseFrame, out: &mut hb_pose_frame) {
    *out = hb_pose_frame::default();
    out.schema_version = msg.schema_version;
    out.frame_number = msg.frame_number;
    out.tracker_timestamp_ns = msg.tracker_timestamp_ns;
    out.sent_timestamp_ns = msg.sent_timestamp_ns;
    out.bridge_receive_ns = msg.bridge_receive_ns;
    out.bridge_publish_ns = msg.bridge_publish_ns;
    copy_name(&mut out.source_id, &msg.source_id);
    let n = msg.hands.len().min(HB_MAX_HANDS);
    out.hand_count = n as u32;
    for (dst, src) in out.hands.iter_mut().zip(&msg.hands[..n]) {
        fill_hand(src, dst);
    }
}

fn fill_hand(src: &HandPose, dst: &mut hb_hand_pose) {
    dst.side = src.side;
    dst.state = src.state;
    dst.labeling_method = src.labeling_method;
    let markers = (src.marker_positions_m.len() / 3).min(HB_MAX_MARKERS);
    dst.marker_count = markers as u32;
    dst.marker_positions_m[..3 * markers].copy_from_slice(&src.marker_positions_m[..3 * markers]);
    for (v, &ok) in dst
        .marker_valid
        .iter_mut()
        .zip(src.marker_valid.iter().take(markers))
    {
        *v = ok as u8;
    }
    let angles = src.joint_angles_rad.len().min(HB_MAX_JOINT_ANGLES);
    dst.joint_angle_count = angles as u32;
    dst.joint_angles_rad[..angles].copy_from_slice(&src.joint_angles_rad[..angles]);
    if let Some(wrist) = &src.wrist {
        if wrist.position_m.len() == 3 && wrist.orientation_xyzw.len() == 4 {
            dst.has_wrist = 1;
            dst.wrist_position_m.copy_from_slice(&wrist.position_m);
            dst.wrist_orientation_xyzw
                .copy_from_slice(&wrist.orientation_xyzw);
        }
    }
    if src.joint_positions_m.len() == 3 * HB_OPENXR_JOINT_COUNT
        && src.joint_orientations_xyzw.len() == 4 * HB_OPENXR_JOINT_COUNT
    {
        dst.has_joints = 1;
        dst.joint_positions_m
            .copy_from_slice(&src.joint_positions_m);
        dst.joint_orientations_xyzw
            .copy_from_slice(&src.joint_orientations_xyzw);
    }
    dst.ik_residual_mm = src.ik_residual_mm;
    dst.ik_iterations = src.ik_iterations;
}

/// Decodes a BridgeStatus payload into `out` (overwritten whole).
pub fn decode_bridge_status(payload: &[u8], out: &mut hb_bridge_status) -> Result<(), DecodeError> {
    let msg = BridgeStatus::decode(payload).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    check_version(msg.schema_version)?;
    *out = hb_bridge_status::default();
    out.schema_version = msg.schema_version;
    out.labeling_method = msg.labeling_method;
    copy_name(&mut out.bridge_id, &msg.bridge_id);
    copy_name(&mut out.software_version, &msg.software_version);
    copy_name(&mut out.marker_set, &msg.marker_set);
    let markers = msg.marker_names.len().min(HB_MAX_MARKERS);
    out.marker_count = markers as u32;
    for (dst, name) in out
        .marker_names
        .iter_mut()
        .zip(&msg.marker_names[..markers])
    {
        copy_name(dst, name);
    }
    let joints = msg.joint_names.len().min(HB_MAX_JOINT_ANGLES);
    out.joint_count = joints as u32;
    for (dst, name) in out.joint_names.iter_mut().zip(&msg.joint_names[..joints]) {
        copy_name(dst, name);
    }
    out.started_unix_ns = msg.started_unix_ns;
    out.frames_received = msg.frames_received;
    out.frames_published = msg.frames_published;
    out.frames_malformed = msg.frames_malformed;
    out.frames_skipped = msg.frames_skipped;
    out.relabels = msg.relabels;
    out.latency_p50_ms = msg.latency_p50_ms;
    out.latency_p99_ms = msg.latency_p99_ms;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::Pose;

    fn sample_hand(side: i32, base: f32) -> HandPose {
        HandPose {
            side,
            state: 1,
            labeling_method: 4,
            marker_positions_m: (0..57).map(|i| base + i as f32 * 0.001).collect(),
            marker_valid: (0..19).map(|i| i % 3 != 0).collect(),
            joint_angles_rad: (0..21).map(|i| i as f32 * 0.05).collect(),
            wrist: Some(Pose {
                position_m: vec![0.1, 0.2, 0.3],
                orientation_xyzw: vec![0.0, 0.0, 0.0, 1.0],
            }),
            joint_positions_m: (0..78).map(|i| i as f32 * 0.01).collect(),
            joint_orientations_xyzw: (0..104)
                .map(|i| if i % 4 == 3 { 1.0 } else { 0.0 })
                .collect(),
            ik_residual_mm: 1.5,
            ik_iterations: 7,
        }
    }

    #[test]
    fn round_trip_keeps_every_value() {
        let msg = HandPoseFrame {
            schema_version: 1,
            source_id: "glove-a".into(),
            frame_number: 42,
            tracker_timestamp_ns: 1,
            sent_timestamp_ns: 2,
            bridge_receive_ns: 3,
            bridge_publish_ns: 4,
            hands: vec![sample_hand(2, 0.5), sample_hand(1, -0.5)],
        };
        let mut out = hb_pose_frame::default();
        decode_pose_frame(&msg.encode_to_vec(), &mut out).unwrap();
        assert_eq!(
            (out.frame_number, out.hand_count, out.bridge_publish_ns),
            (42, 2, 4)
        );
        assert_eq!(name_str(&out.source_id), "glove-a");
        let h = &out.hands[1];
        assert_eq!((h.side, h.marker_count, h.joint_angle_count), (1, 19, 21));
        assert_eq!(
            &h.marker_positions_m[..57],
            &msg.hands[1].marker_positions_m[..]
        );
        assert_eq!(
            h.marker_valid[..19]
                .iter()
                .map(|&v| v == 1)
                .collect::<Vec<_>>(),
            msg.hands[1].marker_valid
        );
        assert_eq!(
            &h.joint_angles_rad[..21],
            &msg.hands[1].joint_angles_rad[..]
        );
        assert_eq!((h.has_wrist, h.has_joints, h.ik_iterations), (1, 1, 7));
        assert_eq!(
            &h.joint_positions_m[..],
            &msg.hands[1].joint_positions_m[..]
        );
    }

    #[test]
    fn lost_hand_has_no_joints_and_extra_hands_are_cut() {
        let lost = HandPose {
            side: 2,
            state: 5,
            ..Default::default()
        };
        let msg = HandPoseFrame {
            schema_version: 1,
            hands: vec![lost.clone(), lost.clone(), lost],
            ..Default::default()
        };
        let mut out = hb_pose_frame::default();
        decode_pose_frame(&msg.encode_to_vec(), &mut out).unwrap();
        assert_eq!(out.hand_count, 2);
        assert_eq!(
            (
                out.hands[0].has_joints,
                out.hands[0].has_wrist,
                out.hands[0].marker_count
            ),
            (0, 0, 0)
        );
    }

    #[test]
    fn newer_schema_and_garbage_are_rejected() {
        let msg = HandPoseFrame {
            schema_version: 2,
            ..Default::default()
        };
        let mut out = hb_pose_frame::default();
        assert_eq!(
            decode_pose_frame(&msg.encode_to_vec(), &mut out),
            Err(DecodeError::Incompatible(2))
        );
        assert!(matches!(
            decode_pose_frame(&[0xff, 0xff, 0xff], &mut out),
            Err(DecodeError::Malformed(_))
        ));
        let unversioned = HandPoseFrame {
            frame_number: 3,
            ..Default::default()
        };
        assert!(matches!(
            decode_pose_frame(&unversioned.encode_to_vec(), &mut out),
            Err(DecodeError::Malformed(_))
        ));
    }

    #[test]
    fn status_names_are_copied() {
        let msg = BridgeStatus {
            schema_version: 1,
            bridge_id: "b1".into(),
            marker_names: vec!["WRA".into(), "WRB".into()],
            joint_names: vec!["thumb_cmc".into()],
            frames_published: 9,
            ..Default::default()
        };
        let mut out = hb_bridge_status::default();
        decode_bridge_status(&msg.encode_to_vec(), &mut out).unwrap();
        assert_eq!(
            (out.marker_count, out.joint_count, out.frames_published),
            (2, 1, 9)
        );
        assert_eq!(name_str(&out.marker_names[1]), "WRB");
        assert_eq!(name_str(&out.bridge_id), "b1");
    }
}
