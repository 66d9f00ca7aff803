// From the wire's frame to Unity's, in plain C# (no UnityEngine), so that it is tested under Mono.
//
// The wire (pose.proto): metres, the tracker's right-handed world frame with +Y up (the OptiTrack
// and OpenXR convention); quaternions (x, y, z, w) rotate joint-local to world; OpenXR joint frames
// have +Y on the back of the hand and -Z towards the fingertips.
//
// Unity: metres, left-handed, +Y up, +Z forward. The change of frame is the mirror z -> -z:
//   position (x, y, z)        -> (x, y, -z)
//   rotation (x, y, z, w)     -> (-x, -y, z, w)      (R' = M R M with M = diag(1, 1, -1))
// so a joint's fingertip direction, local -Z on the wire, is local +Z (forward) in Unity and the
// back of the hand stays local +Y: the convention of Unity's XR Hands package.
using System;

namespace Handbridge
{
    /// <summary>A 3-vector (metres unless stated).</summary>
    [Serializable]
    public struct Vec3
    {
        public float X, Y, Z;
        public Vec3(float x, float y, float z) { X = x; Y = y; Z = z; }
        public override string ToString() { return string.Format("({0}, {1}, {2})", X, Y, Z); }
    }

    /// <summary>A quaternion (x, y, z, w).</summary>
    [Serializable]
    public struct Quat
    {
        public float X, Y, Z, W;
        public Quat(float x, float y, float z, float w) { X = x; Y = y; Z = z; W = w; }

        /// <summary>This rotation applied to v (in the handedness the quaternion was made in).</summary>
        public Vec3 Rotate(Vec3 v)
        {
            // v' = v + 2 w (q x v) + 2 q x (q x v)
            float cx = Y * v.Z - Z * v.Y, cy = Z * v.X - X * v.Z, cz = X * v.Y - Y * v.X;
            float dx = Y * cz - Z * cy, dy = Z * cx - X * cz, dz = X * cy - Y * cx;
            return new Vec3(v.X + 2f * (W * cx + dx), v.Y + 2f * (W * cy + dy), v.Z + 2f * (W * cz + dz));
        }

        public override string ToString() { return string.Format("({0}, {1}, {2}, {3})", X, Y, Z, W); }
    }

    /// <summary>Right-handed wire frame (Y up, metres) to Unity's left-handed frame (Y up, metres).</summary>
    public static class CoordinateConversion
    {
        /// <summary>A wire position (metres, right-handed) in Unity's frame (metres, left-handed).</summary>
        public static Vec3 ToUnityPosition(Vec3 p) { return new Vec3(p.X, p.Y, -p.Z); }

        /// <summary>A wire rotation (right-handed) as the same physical rotation in Unity's frame.</summary>
        public static Quat ToUnityRotation(Quat q) { return new Quat(-q.X, -q.Y, q.Z, q.W); }

        /// <summary>OpenXR joint j of a hand in Unity's frame (tracking space; metres).</summary>
        public static void JointToUnity(ref HandPose hand, int joint, out Vec3 position, out Quat rotation)
        {
            Vec3 p; Quat q;
            hand.Joint(joint, out p, out q);
            position = ToUnityPosition(p);
            rotation = ToUnityRotation(q);
        }
    }

    /// <summary>The 26 joints of XR_EXT_hand_tracking, in wire order.</summary>
    public enum OpenXRJoint
    {
        Palm = 0, Wrist,
        ThumbMetacarpal, ThumbProximal, ThumbDistal, ThumbTip,
        IndexMetacarpal, IndexProximal, IndexIntermediate, IndexDistal, IndexTip,
        MiddleMetacarpal, MiddleProximal, MiddleIntermediate, MiddleDistal, MiddleTip,
        RingMetacarpal, RingProximal, RingIntermediate, RingDistal, RingTip,
        LittleMetacarpal, LittleProximal, LittleIntermediate, LittleDistal, LittleTip,
    }

    /// <summary>Which OpenXR joint drives which humanoid bone (UnityEngine.HumanBodyBones names).</summary>
    public static class HumanoidHandMap
    {
        /// <summary>Bone suffix (after "Left"/"Right") and its OpenXR joint; Unity's thumb
        /// Proximal/Intermediate/Distal are OpenXR's thumb Metacarpal/Proximal/Distal.</summary>
        public static readonly string[] BoneSuffixes =
        {
            "Hand",
            "ThumbProximal", "ThumbIntermediate", "ThumbDistal",
            "IndexProximal", "IndexIntermediate", "IndexDistal",
            "MiddleProximal", "MiddleIntermediate", "MiddleDistal",
            "RingProximal", "RingIntermediate", "RingDistal",
            "LittleProximal", "LittleIntermediate", "LittleDistal",
        };

        public static readonly OpenXRJoint[] Joints =
        {
            OpenXRJoint.Wrist,
            OpenXRJoint.ThumbMetacarpal, OpenXRJoint.ThumbProximal, OpenXRJoint.ThumbDistal,
            OpenXRJoint.IndexProximal, OpenXRJoint.IndexIntermediate, OpenXRJoint.IndexDistal,
            OpenXRJoint.MiddleProximal, OpenXRJoint.MiddleIntermediate, OpenXRJoint.MiddleDistal,
            OpenXRJoint.RingProximal, OpenXRJoint.RingIntermediate, OpenXRJoint.RingDistal,
            OpenXRJoint.LittleProximal, OpenXRJoint.LittleIntermediate, OpenXRJoint.LittleDistal,
        };

        /// <summary>The HumanBodyBones name of row i for a side, e.g. "LeftIndexProximal".</summary>
        public static string BoneName(HandSide side, int i)
        {
            if (side != HandSide.Left && side != HandSide.Right)
                throw new ArgumentException("side must be Left or Right, got " + side, "side");
            return (side == HandSide.Left ? "Left" : "Right") + BoneSuffixes[i];
        }
    }
}
