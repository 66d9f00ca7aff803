// A managed client over the native library: one Zenoh session and one source's pose stream.
// Allocation-free per frame: PollLatest copies into a PoseFrame the caller keeps.
using System;

namespace Handbridge
{
    /// <summary>A failed native call: its Result code and the library's message.</summary>
    public class HandbridgeException : Exception
    {
        public readonly Result Code;
        public HandbridgeException(Result code, string message) : base(message) { Code = code; }
    }

    /// <summary>What PollLatest found.</summary>
    public enum PollResult
    {
        /// <summary>A frame not seen by the previous poll was copied.</summary>
        NewFrame,
        /// <summary>The same frame as the previous poll was copied again.</summary>
        SameFrame,
        /// <summary>Nothing has arrived yet; the frame is untouched.</summary>
        NoFrame,
    }

    /// <summary>A bridge's status with managed strings (BridgeStatus decoded).</summary>
    public sealed class BridgeStatusInfo
    {
        public string BridgeId, SoftwareVersion, MarkerSet;
        public string[] MarkerNames, JointNames;
        public ulong FramesReceived, FramesPublished, FramesMalformed, FramesSkipped, Relabels;
        public float LatencyP50Ms, LatencyP99Ms;
    }

    /// <summary>Subscribes to one source's poses ("*": every source). Dispose it to close the session.</summary>
    public sealed class HandPoseClient : IDisposable
    {
        IntPtr _session, _subscriber;

        HandPoseClient(IntPtr session, string sourceId, uint queueCapacity)
        {
            IntPtr sub;
            Result r = NativeMethods.hb_subscribe(session, NativeMethods.CString(sourceId), queueCapacity, out sub);
            if (r < 0)
            {
                // This object never owns the session: its finalizer must not close it again.
                HandbridgeException failure = Failure(r);
                NativeMethods.hb_session_close(session);
                GC.SuppressFinalize(this);
                throw failure;
            }
            _session = session;
            _subscriber = sub;
        }

        /// <summary>Connects to a bridge endpoint, e.g. "tcp/127.0.0.1:7447"; succeeds with no bridge
        /// there yet (State stays Disconnected). queueCapacity > 0 keeps that many frames for TryDequeue.</summary>
        public static HandPoseClient Connect(string endpoint, string sourceId, uint queueCapacity = 0)
        {
            CheckAbi();
            IntPtr session;
            Result r = NativeMethods.hb_session_open_endpoint(NativeMethods.CString(endpoint), out session);
            if (r < 0) throw Failure(r);
            return new HandPoseClient(session, sourceId, queueCapacity);
        }

        /// <summary>Opens the session from a Zenoh JSON5 configuration string.</summary>
        public static HandPoseClient FromConfig(string json5, string sourceId, uint queueCapacity = 0)
        {
            CheckAbi();
            IntPtr session;
            Result r = NativeMethods.hb_session_open_config(NativeMethods.CString(json5), out session);
            if (r < 0) throw Failure(r);
            return new HandPoseClient(session, sourceId, queueCapacity);
        }

        /// <summary>Throws when this binding's struct layouts differ from the loaded library's.</summary>
        public static unsafe void CheckAbi()
        {
            CheckSize("hb_pose_frame", sizeof(PoseFrame), NativeMethods.hb_pose_frame_size());
            CheckSize("hb_bridge_status", sizeof(BridgeStatus), NativeMethods.hb_bridge_status_size());
            CheckSize("hb_subscriber_stats", sizeof(SubscriberStats), NativeMethods.hb_subscriber_stats_size());
        }

        static void CheckSize(string name, int managed, UIntPtr native)
        {
            if ((ulong)managed != native.ToUInt64())
                throw new HandbridgeException(Result.ErrIncompatible, string.Format(
                    "{0} is {1} bytes in the native library but {2} in these bindings: update them together",
                    name, native.ToUInt64(), managed));
        }

        /// <summary>The library's version string.</summary>
        public static string Version { get { return NativeMethods.FromCString(NativeMethods.hb_version()); } }

        /// <summary>What the session knows about the bridge (never blocks).</summary>
        public ConnectionState State
        {
            get { return _subscriber == IntPtr.Zero ? ConnectionState.Closed : NativeMethods.hb_subscriber_state(_subscriber); }
        }

        /// <summary>Copies the latest frame into frame; call it every game frame.</summary>
        public PollResult PollLatest(ref PoseFrame frame)
        {
            Result r = NativeMethods.hb_subscriber_poll_latest(Live(), ref frame);
            if (r == Result.Ok) return PollResult.NewFrame;
            if (r == Result.NoNewFrame) return PollResult.SameFrame;
            if (r == Result.NoFrame) return PollResult.NoFrame;
            throw Failure(r);
        }

        /// <summary>Moves the oldest queued frame into frame; false when none is queued.</summary>
        public bool TryDequeue(ref PoseFrame frame)
        {
            Result r = NativeMethods.hb_subscriber_poll_next(Live(), ref frame);
            if (r == Result.Ok) return true;
            if (r == Result.NoFrame) return false;
            throw Failure(r);
        }

        /// <summary>Counters since subscribing.</summary>
        public SubscriberStats Stats
        {
            get
            {
                SubscriberStats s;
                Result r = NativeMethods.hb_subscriber_get_stats(Live(), out s);
                if (r < 0) throw Failure(r);
                return s;
            }
        }

        /// <summary>Asks the bridges for their status, blocking up to timeoutMs (not for Update()).</summary>
        public unsafe BridgeStatusInfo[] QueryStatus(uint timeoutMs)
        {
            Live();
            var raw = new BridgeStatus[4];
            UIntPtr count;
            Result r;
            fixed (BridgeStatus* p = raw)
                r = NativeMethods.hb_session_query_status(_session, timeoutMs, p, (UIntPtr)raw.Length, out count);
            if (r < 0) throw Failure(r);
            var result = new BridgeStatusInfo[(int)count.ToUInt64()];
            for (int i = 0; i < result.Length; i++) result[i] = Decode(ref raw[i]);
            return result;
        }

        static unsafe BridgeStatusInfo Decode(ref BridgeStatus s)
        {
            var info = new BridgeStatusInfo();
            fixed (byte* id = s.BridgeId) info.BridgeId = NativeMethods.Utf8(id, 64);
            fixed (byte* v = s.SoftwareVersion) info.SoftwareVersion = NativeMethods.Utf8(v, 64);
            fixed (byte* m = s.MarkerSet) info.MarkerSet = NativeMethods.Utf8(m, 64);
            info.MarkerNames = new string[s.MarkerCount];
            info.JointNames = new string[s.JointCount];
            fixed (byte* names = s.MarkerNames)
                for (int i = 0; i < info.MarkerNames.Length; i++) info.MarkerNames[i] = NativeMethods.Utf8(names + 64 * i, 64);
            fixed (byte* names = s.JointNames)
                for (int i = 0; i < info.JointNames.Length; i++) info.JointNames[i] = NativeMethods.Utf8(names + 64 * i, 64);
            info.FramesReceived = s.FramesReceived;
            info.FramesPublished = s.FramesPublished;
            info.FramesMalformed = s.FramesMalformed;
            info.FramesSkipped = s.FramesSkipped;
            info.Relabels = s.Relabels;
            info.LatencyP50Ms = s.LatencyP50Ms;
            info.LatencyP99Ms = s.LatencyP99Ms;
            return info;
        }

        IntPtr Live()
        {
            if (_subscriber == IntPtr.Zero) throw new ObjectDisposedException("HandPoseClient");
            return _subscriber;
        }

        static HandbridgeException Failure(Result r)
        {
            return new HandbridgeException(r, r + ": " + NativeMethods.FromCString(NativeMethods.hb_last_error_message()));
        }

        /// <summary>Closes the subscription and the session. Idempotent.</summary>
        public void Dispose()
        {
            if (_subscriber != IntPtr.Zero) { NativeMethods.hb_subscriber_close(_subscriber); _subscriber = IntPtr.Zero; }
            if (_session != IntPtr.Zero) { NativeMethods.hb_session_close(_session); _session = IntPtr.Zero; }
            GC.SuppressFinalize(this);
        }

        ~HandPoseClient() { Dispose(); }
    }
}
