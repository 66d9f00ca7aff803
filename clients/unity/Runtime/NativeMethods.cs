// P/Invoke bindings of the handbridge native library (clients/native/include/handbridge.h).
// The structs mirror the C structs field for field (blittable, no marshalling copies): the
// tests compare Marshal.SizeOf with hb_pose_frame_size() and friends at start-up.
//
// Units and frames are the wire's: metres, the tracker's right-handed world frame, quaternions
// (x, y, z, w) from joint-local to world, radians. CoordinateConversion turns them into Unity's
// left-handed frame.
using System;
using System.Runtime.InteropServices;
using System.Text;

namespace Handbridge
{
    /// <summary>hb_result: 0 and positive are success, negative are failures.</summary>
    public enum Result
    {
        Ok = 0,
        NoNewFrame = 1,
        NoFrame = 2,
        ErrNullArgument = -1,
        ErrInvalidArgument = -2,
        ErrZenoh = -3,
        ErrTimeout = -4,
        ErrIncompatible = -5,
        ErrClosed = -6,
        ErrDecode = -7,
        ErrInternal = -8,
    }

    /// <summary>hb_connection_state: what the session knows about the bridge.</summary>
    public enum ConnectionState
    {
        /// <summary>No bridge seen since opening (none running, or a wrong endpoint).</summary>
        Disconnected = 0,
        /// <summary>A bridge of this wire schema is alive.</summary>
        Connected = 1,
        /// <summary>A bridge was seen and went away; Zenoh keeps retrying.</summary>
        Reconnecting = 2,
        /// <summary>Only bridges of a newer wire schema are alive, or the last frame was newer.</summary>
        Incompatible = 3,
        /// <summary>The client was disposed.</summary>
        Closed = 4,
    }

    /// <summary>pose.proto's Side.</summary>
    public enum HandSide { Unspecified = 0, Left = 1, Right = 2 }

    /// <summary>pose.proto's TrackingState.</summary>
    public enum TrackingState { Unspecified = 0, Tracked = 1, Relabeled = 2, Implausible = 3, TooFewMarkers = 4, Lost = 5 }

    /// <summary>hb_hand_pose: one hand, metres, right-handed tracker frame.</summary>
    [StructLayout(LayoutKind.Sequential)]
    public unsafe struct HandPose
    {
        public const int MaxMarkers = 32;
        public const int MaxJointAngles = 32;
        public const int OpenXRJointCount = 26;

        public int Side;
        public int State;
        public int LabelingMethod;
        public uint MarkerCount;
        public fixed float MarkerPositionsM[96];
        public fixed byte MarkerValid[32];
        public uint JointAngleCount;
        public fixed float JointAnglesRad[32];
        public uint HasWrist;
        public fixed float WristPositionM[3];
        public fixed float WristOrientationXyzw[4];
        public uint HasJoints;
        public fixed float JointPositionsM[78];
        public fixed float JointOrientationsXyzw[104];
        public float IkResidualMm;
        public uint IkIterations;

        public HandSide HandSide { get { return (HandSide)Side; } }
        public TrackingState TrackingState { get { return (TrackingState)State; } }

        /// <summary>Joint angle i in radians (order of BridgeStatusInfo.JointNames).</summary>
        public float JointAngle(int i)
        {
            if (i < 0 || i >= JointAngleCount) throw new ArgumentOutOfRangeException("i", i, "joint angle index");
            fixed (float* p = JointAnglesRad) return p[i];
        }

        /// <summary>OpenXR joint j (XR_EXT_hand_tracking order), right-handed metres.</summary>
        public void Joint(int j, out Vec3 positionM, out Quat orientation)
        {
            if (j < 0 || j >= OpenXRJointCount) throw new ArgumentOutOfRangeException("j", j, "OpenXR joint index");
            fixed (float* p = JointPositionsM) positionM = new Vec3(p[3 * j], p[3 * j + 1], p[3 * j + 2]);
            fixed (float* q = JointOrientationsXyzw) orientation = new Quat(q[4 * j], q[4 * j + 1], q[4 * j + 2], q[4 * j + 3]);
        }

        /// <summary>Marker i (marker-set order), right-handed metres; false when not observed.</summary>
        public bool Marker(int i, out Vec3 positionM)
        {
            if (i < 0 || i >= MarkerCount) throw new ArgumentOutOfRangeException("i", i, "marker index");
            fixed (float* p = MarkerPositionsM) positionM = new Vec3(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
            fixed (byte* v = MarkerValid) return v[i] != 0;
        }

        /// <summary>The wrist pose, right-handed metres; false when the bridge sent none.</summary>
        public bool Wrist(out Vec3 positionM, out Quat orientation)
        {
            fixed (float* p = WristPositionM) positionM = new Vec3(p[0], p[1], p[2]);
            fixed (float* q = WristOrientationXyzw) orientation = new Quat(q[0], q[1], q[2], q[3]);
            return HasWrist != 0;
        }
    }

    /// <summary>hb_pose_frame: one frame from the bridge plus the client's receipt time.</summary>
    [StructLayout(LayoutKind.Sequential)]
    public unsafe struct PoseFrame
    {
        public uint SchemaVersion;
        public uint HandCount;
        public ulong FrameNumber;
        public ulong TrackerTimestampNs;
        public ulong SentTimestampNs;
        public ulong BridgeReceiveNs;
        public ulong BridgePublishNs;
        public ulong ClientReceiveNs;
        public ulong Sequence;
        public fixed byte SourceIdUtf8[64];
        public HandPose Hand0;
        public HandPose Hand1;

        public string SourceId { get { fixed (byte* p = SourceIdUtf8) return NativeMethods.Utf8(p, 64); } }

        /// <summary>Hand i (0 or 1) of HandCount.</summary>
        public HandPose Hand(int i)
        {
            if (i < 0 || i >= HandCount) throw new ArgumentOutOfRangeException("i", i, "hand index");
            return i == 0 ? Hand0 : Hand1;
        }

        /// <summary>The index of the hand of this side, or -1 when the frame has none.</summary>
        public int FindHand(HandSide side)
        {
            if (HandCount > 0 && Hand0.Side == (int)side) return 0;
            if (HandCount > 1 && Hand1.Side == (int)side) return 1;
            return -1;
        }
    }

    /// <summary>hb_subscriber_stats: counters since subscribing.</summary>
    [StructLayout(LayoutKind.Sequential)]
    public struct SubscriberStats
    {
        public ulong FramesReceived;
        public ulong FramesDropped;
        public ulong FramesMissing;
        public ulong FramesIncompatible;
        public ulong FramesMalformed;
        public ulong LastFrameNumber;
    }

    /// <summary>hb_bridge_status (status.proto's BridgeStatus), strings as fixed UTF-8.</summary>
    [StructLayout(LayoutKind.Sequential)]
    public unsafe struct BridgeStatus
    {
        public uint SchemaVersion;
        public int LabelingMethod;
        public fixed byte BridgeId[64];
        public fixed byte SoftwareVersion[64];
        public fixed byte MarkerSet[64];
        public uint MarkerCount;
        public uint JointCount;
        public fixed byte MarkerNames[64 * 32];
        public fixed byte JointNames[64 * 32];
        public ulong StartedUnixNs;
        public ulong FramesReceived;
        public ulong FramesPublished;
        public ulong FramesMalformed;
        public ulong FramesSkipped;
        public ulong Relabels;
        public float LatencyP50Ms;
        public float LatencyP99Ms;
    }

    /// <summary>The C functions. Prefer HandPoseClient, which checks every result.</summary>
    public static unsafe class NativeMethods
    {
#if UNITY_IOS && !UNITY_EDITOR
        public const string Library = "__Internal";
#else
        public const string Library = "handbridge";
#endif

        [DllImport(Library)] public static extern IntPtr hb_version();
        [DllImport(Library)] public static extern uint hb_schema_version();
        [DllImport(Library)] public static extern UIntPtr hb_pose_frame_size();
        [DllImport(Library)] public static extern UIntPtr hb_bridge_status_size();
        [DllImport(Library)] public static extern UIntPtr hb_subscriber_stats_size();
        [DllImport(Library)] public static extern IntPtr hb_result_name(int code);
        [DllImport(Library)] public static extern IntPtr hb_last_error_message();
        [DllImport(Library)] public static extern Result hb_session_open_config(byte[] json5Utf8, out IntPtr session);
        [DllImport(Library)] public static extern Result hb_session_open_endpoint(byte[] endpointUtf8, out IntPtr session);
        [DllImport(Library)] public static extern ConnectionState hb_session_state(IntPtr session);
        [DllImport(Library)] public static extern Result hb_session_query_status(IntPtr session, uint timeoutMs, BridgeStatus* statuses, UIntPtr capacity, out UIntPtr count);
        [DllImport(Library)] public static extern void hb_session_close(IntPtr session);
        [DllImport(Library)] public static extern Result hb_subscribe(IntPtr session, byte[] sourceIdUtf8, uint queueCapacity, out IntPtr subscriber);
        [DllImport(Library)] public static extern Result hb_subscriber_poll_latest(IntPtr subscriber, ref PoseFrame frame);
        [DllImport(Library)] public static extern Result hb_subscriber_poll_next(IntPtr subscriber, ref PoseFrame frame);
        [DllImport(Library)] public static extern Result hb_subscriber_get_stats(IntPtr subscriber, out SubscriberStats stats);
        [DllImport(Library)] public static extern ConnectionState hb_subscriber_state(IntPtr subscriber);
        [DllImport(Library)] public static extern void hb_subscriber_close(IntPtr subscriber);

        /// <summary>NUL-terminated UTF-8 for a C string argument.</summary>
        public static byte[] CString(string text)
        {
            if (text == null) return null;
            return Encoding.UTF8.GetBytes(text + "\0");
        }

        /// <summary>A fixed NUL-terminated UTF-8 field as a string.</summary>
        public static string Utf8(byte* p, int capacity)
        {
            int n = 0;
            while (n < capacity && p[n] != 0) n++;
            return Encoding.UTF8.GetString(p, n);
        }

        /// <summary>A static or thread-local C string as a string.</summary>
        public static string FromCString(IntPtr p)
        {
            if (p == IntPtr.Zero) return "";
            int n = 0;
            while (Marshal.ReadByte(p, n) != 0) n++;
            return Encoding.UTF8.GetString((byte*)p, n);
        }
    }
}
