//! The plain `#[repr(C)]` structs and enums of the C ABI (mirrored in `include/handbridge.h`,
//! the C# bindings and the C++ wrapper). Every field is 4- or 8-byte aligned without padding,
//! so the layouts match C, C# `LayoutKind.Sequential` and C++ on every platform.
//!
//! Units and frames are those of pose.proto: metres, the tracker's right-handed world frame,
//! quaternions (x, y, z, w) from joint-local to world, radians.
#![allow(non_camel_case_types)]

/// Wire schema version this library decodes; frames and statuses of a newer version are
/// rejected and reported as HB_STATE_INCOMPATIBLE.
pub const HB_SCHEMA_VERSION: u32 = 1;
/// Most hands in one frame (left and right); further hands are dropped.
pub const HB_MAX_HANDS: usize = 2;
/// Most labeled markers per hand (the default glove has 19); further markers are dropped.
pub const HB_MAX_MARKERS: usize = 32;
/// Most joint angles per hand (the bridge's hand model has 21); further angles are dropped.
pub const HB_MAX_JOINT_ANGLES: usize = 32;
/// The 26 OpenXR hand joints of XR_EXT_hand_tracking (palm, wrist, thumb metacarpal..tip, ...).
pub const HB_OPENXR_JOINT_COUNT: usize = 26;
/// Capacity of every fixed string field, including its terminating NUL (longer text is cut).
pub const HB_NAME_CAPACITY: usize = 64;

/// Result of every fallible call: HB_OK and the non-negative codes are success, negative codes
/// are failures explained by hb_last_error_message().
#[repr(i32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum hb_result {
    /// Success; for a poll: a frame not returned by the previous poll was copied.
    HB_OK = 0,
    /// Poll only: the same frame as the previous poll was copied again (nothing new arrived).
    HB_NO_NEW_FRAME = 1,
    /// Poll only: nothing has arrived yet (or the queue is empty); the output is untouched.
    HB_NO_FRAME = 2,
    /// A required pointer argument was NULL.
    HB_ERR_NULL_ARGUMENT = -1,
    /// An argument was malformed: bad UTF-8, JSON5, endpoint or key expression.
    HB_ERR_INVALID_ARGUMENT = -2,
    /// Zenoh refused: the session could not be opened or a declaration failed.
    HB_ERR_ZENOH = -3,
    /// No bridge answered the status query within the timeout.
    HB_ERR_TIMEOUT = -4,
    /// The bridge speaks a newer wire schema than this library.
    HB_ERR_INCOMPATIBLE = -5,
    /// The session was closed.
    HB_ERR_CLOSED = -6,
    /// A reply could not be decoded.
    HB_ERR_DECODE = -7,
    /// A bug inside the library was caught before it could cross the boundary.
    HB_ERR_INTERNAL = -8,
}

/// What a session knows about the bridge.
#[repr(i32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum hb_connection_state {
    /// No bridge seen since the session opened (none running, or a wrong endpoint).
    HB_STATE_DISCONNECTED = 0,
    /// At least one bridge of this schema version is alive (its liveliness token is present).
    HB_STATE_CONNECTED = 1,
    /// A bridge was seen and has gone away; Zenoh keeps retrying the connection.
    HB_STATE_RECONNECTING = 2,
    /// Only bridges of a newer wire schema are alive, or the last frame had a newer version.
    HB_STATE_INCOMPATIBLE = 3,
    /// hb_session_close() was called (only reported to subscribers that outlive the session).
    HB_STATE_CLOSED = 4,
}

/// hb_hand_pose.side: the values of pose.proto's Side.
#[repr(i32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum hb_side {
    HB_SIDE_UNSPECIFIED = 0,
    HB_SIDE_LEFT = 1,
    HB_SIDE_RIGHT = 2,
}

/// hb_hand_pose.state: the values of pose.proto's TrackingState.
#[repr(i32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum hb_tracking_state {
    HB_TRACKING_UNSPECIFIED = 0,
    HB_TRACKING_TRACKED = 1,
    HB_TRACKING_RELABELED = 2,
    HB_TRACKING_IMPLAUSIBLE = 3,
    HB_TRACKING_TOO_FEW_MARKERS = 4,
    HB_TRACKING_LOST = 5,
}

/// hb_hand_pose.labeling_method: the values of pose.proto's LabelingMethod.
#[repr(i32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum hb_labeling_method {
    HB_LABELING_UNSPECIFIED = 0,
    HB_LABELING_TRACKING = 1,
    HB_LABELING_RPA = 2,
    HB_LABELING_PCA = 3,
    HB_LABELING_PALMP = 4,
    HB_LABELING_MULTI = 5,
}

/// One hand of a frame (pose.proto's HandPose). Enum fields are int32 so that values added by
/// a newer bridge stay representable.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct hb_hand_pose {
    /// hb_side value.
    pub side: i32,
    /// hb_tracking_state value.
    pub state: i32,
    /// hb_labeling_method value.
    pub labeling_method: i32,
    /// Number of valid entries in marker_positions_m (x, y, z each) and marker_valid.
    pub marker_count: u32,
    /// Labeled markers in marker-set order (hb_bridge_status.marker_names), metres.
    pub marker_positions_m: [f32; 96],
    /// 1 where marker i was observed this frame, else 0.
    pub marker_valid: [u8; HB_MAX_MARKERS],
    /// Number of valid entries in joint_angles_rad.
    pub joint_angle_count: u32,
    /// Joint angles, radians, in the order of hb_bridge_status.joint_names.
    pub joint_angles_rad: [f32; HB_MAX_JOINT_ANGLES],
    /// 1 when wrist_position_m and wrist_orientation_xyzw are set.
    pub has_wrist: u32,
    /// Wrist position, metres, right-handed tracker frame.
    pub wrist_position_m: [f32; 3],
    /// Wrist orientation, unit quaternion (x, y, z, w), wrist-local to world.
    pub wrist_orientation_xyzw: [f32; 4],
    /// 1 when the 26 OpenXR joints below are set (0 when the hand is lost).
    pub has_joints: u32,
    /// OpenXR joint positions, 26 x (x, y, z), metres, XR_EXT_hand_tracking order.
    pub joint_positions_m: [f32; 78],
    /// OpenXR joint orientations, 26 x (x, y, z, w), joint-local to world.
    pub joint_orientations_xyzw: [f32; 104],
    /// RMS distance between observed and model markers after IK, millimetres.
    pub ik_residual_mm: f32,
    /// IK iterations spent on this frame.
    pub ik_iterations: u32,
}

/// One frame from the bridge (pose.proto's HandPoseFrame) plus what the client adds.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct hb_pose_frame {
    /// Wire schema version of the message (never newer than HB_SCHEMA_VERSION here).
    pub schema_version: u32,
    /// Number of valid entries in hands.
    pub hand_count: u32,
    /// Tracker frame counter copied from the MarkerFrame.
    pub frame_number: u64,
    /// Tracker clock at exposure, nanoseconds (any epoch).
    pub tracker_timestamp_ns: u64,
    /// Tracker-side publisher wall clock at sending (Unix epoch ns).
    pub sent_timestamp_ns: u64,
    /// Bridge wall clock at receipt (Unix epoch ns).
    pub bridge_receive_ns: u64,
    /// Bridge wall clock at publication (Unix epoch ns).
    pub bridge_publish_ns: u64,
    /// This client's wall clock when the frame arrived (Unix epoch ns).
    pub client_receive_ns: u64,
    /// 1-based count of frames this subscriber has accepted; this frame's rank.
    pub sequence: u64,
    /// The marker source, NUL-terminated UTF-8.
    pub source_id: [u8; HB_NAME_CAPACITY],
    /// The hands, hand_count of them.
    pub hands: [hb_hand_pose; HB_MAX_HANDS],
}

/// Counters of one subscriber since it was declared.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct hb_subscriber_stats {
    /// Frames decoded and accepted.
    pub frames_received: u64,
    /// Accepted frames dropped from the hb_poll_next queue because it was full.
    pub frames_dropped: u64,
    /// Frame-number gaps seen (sum of missing numbers between consecutive frames).
    pub frames_missing: u64,
    /// Frames rejected because their schema version is newer than HB_SCHEMA_VERSION.
    pub frames_incompatible: u64,
    /// Payloads that are not a HandPoseFrame.
    pub frames_malformed: u64,
    /// frame_number of the last accepted frame (0 before the first).
    pub last_frame_number: u64,
}

/// The status of one bridge (status.proto's BridgeStatus). Strings are NUL-terminated UTF-8.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct hb_bridge_status {
    pub schema_version: u32,
    /// hb_labeling_method value the bridge relabels with.
    pub labeling_method: i32,
    pub bridge_id: [u8; HB_NAME_CAPACITY],
    pub software_version: [u8; HB_NAME_CAPACITY],
    pub marker_set: [u8; HB_NAME_CAPACITY],
    /// Number of valid rows in marker_names (the order of hb_hand_pose.marker_positions_m).
    pub marker_count: u32,
    /// Number of valid rows in joint_names (the order of hb_hand_pose.joint_angles_rad).
    pub joint_count: u32,
    pub marker_names: [[u8; HB_NAME_CAPACITY]; HB_MAX_MARKERS],
    pub joint_names: [[u8; HB_NAME_CAPACITY]; HB_MAX_JOINT_ANGLES],
    pub started_unix_ns: u64,
    pub frames_received: u64,
    pub frames_published: u64,
    pub frames_malformed: u64,
    pub frames_skipped: u64,
    pub relabels: u64,
    /// Bridge processing time (publish - receive), recent median and 99th percentile, ms.
    pub latency_p50_ms: f32,
    pub latency_p99_ms: f32,
}

macro_rules! zeroed_default {
    ($($t:ty),*) => {$(
        impl Default for $t {
            fn default() -> Self {
                // SAFETY: plain old data of integers and floats, for which all-zero is valid.
                unsafe { std::mem::zeroed() }
            }
        }
    )*};
}
zeroed_default!(hb_hand_pose, hb_pose_frame, hb_bridge_status);

/// Copies `text` into a fixed NUL-terminated field, cut at a UTF-8 boundary if too long.
pub fn copy_name(dst: &mut [u8; HB_NAME_CAPACITY], text: &str) {
    let mut n = text.len().min(HB_NAME_CAPACITY - 1);
    while !text.is_char_boundary(n) {
        n -= 1;
    }
    dst.fill(0);
    dst[..n].copy_from_slice(&text.as_bytes()[..n]);
}

/// The text of a fixed NUL-terminated field.
pub fn name_str(src: &[u8; HB_NAME_CAPACITY]) -> &str {
    let end = src.iter().position(|&b| b == 0).unwrap_or(src.len());
    std::str::from_utf8(&src[..end]).unwrap_or("")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_have_no_padding() {
        assert_eq!(std::mem::size_of::<hb_hand_pose>(), 4 * 334);
        assert_eq!(
            std::mem::size_of::<hb_pose_frame>(),
            8 + 7 * 8 + 64 + 2 * 4 * 334
        );
        assert_eq!(std::mem::size_of::<hb_subscriber_stats>(), 48);
    }

    #[test]
    fn copy_name_cuts_at_char_boundary() {
        let mut dst = [0xffu8; HB_NAME_CAPACITY];
        copy_name(&mut dst, "glove");
        assert_eq!(name_str(&dst), "glove");
        let long = "é".repeat(40); // 80 bytes
        copy_name(&mut dst, &long);
        assert_eq!(name_str(&dst), "é".repeat(31));
        assert_eq!(dst[HB_NAME_CAPACITY - 1], 0);
    }
}
