// Drives a humanoid rig's hand and finger bones from the pose stream, and exposes the 26 OpenXR
// joints in Unity's frame. Unity only (the rest of the package compiles without UnityEngine).
//
// Frames: the wire is right-handed metres (Y up); CoordinateConversion mirrors it into Unity's
// left-handed frame. Joint poses are in trackingSpace (the Transform that stands for the tracker's
// origin; the scene origin when unset). Bones get rotations only (the rig keeps its bone lengths);
// the hand bone also follows the wrist position when driveWristPosition is on.
//
// Calibration: at Start the driver reads, for every bone of the rig in its rest pose, the local
// axis that points to its child bone (the fingertip direction) and the local axis of the back of
// the hand. A joint rotation maps OpenXR-in-Unity local +Z (fingertips) and +Y (back of the hand)
// to world; the bone rotation is that rotation times the rest offset, so any rig naming its bones
// with HumanBodyBones works without per-rig axis settings.
#if UNITY_5_3_OR_NEWER
using System;
using UnityEngine;

namespace Handbridge
{
    [DisallowMultipleComponent]
    public sealed class HandPoseDriver : MonoBehaviour
    {
        [Tooltip("Bridge endpoint, e.g. tcp/192.168.1.10:7447 (ignored when zenohConfigJson5 is set)")]
        public string endpoint = "tcp/127.0.0.1:7447";
        [Tooltip("Optional Zenoh JSON5 configuration; replaces the endpoint")]
        [TextArea] public string zenohConfigJson5 = "";
        [Tooltip("Marker source id (the last chunk of handtrack/v1/poses/<source_id>)")]
        public string sourceId = "optitrack";
        public HandSide side = HandSide.Right;
        [Tooltip("Humanoid rig whose bones are driven (HumanBodyBones); none: joints only")]
        public Animator animator;
        [Tooltip("Where the tracker's origin is in the scene; none: the scene origin")]
        public Transform trackingSpace;
        public bool driveWristPosition = true;

        /// <summary>The 26 OpenXR joints in Unity's frame (world space), valid when HasPose.</summary>
        public readonly Pose[] Joints = new Pose[HandPose.OpenXRJointCount];
        public bool HasPose { get; private set; }
        public ConnectionState State { get; private set; }
        public TrackingState Tracking { get; private set; }
        public ulong FrameNumber { get; private set; }

        HandPoseClient _client;
        PoseFrame _frame;
        Transform[] _bones;
        Quaternion[] _restOffset;

        void Start()
        {
            try
            {
                _client = string.IsNullOrEmpty(zenohConfigJson5)
                    ? HandPoseClient.Connect(endpoint, sourceId)
                    : HandPoseClient.FromConfig(zenohConfigJson5, sourceId);
            }
            catch (Exception e)  // DllNotFoundException, HandbridgeException: report, keep the scene running
            {
                Debug.LogError("HandPoseDriver: cannot start the handbridge client: " + e.Message, this);
                enabled = false;
                return;
            }
            if (animator != null && animator.isHuman) CalibrateRig();
        }

        void CalibrateRig()
        {
            int n = HumanoidHandMap.BoneSuffixes.Length;
            _bones = new Transform[n];
            _restOffset = new Quaternion[n];
            Transform wrist = Bone(0), index = Bone(4), little = Bone(13);
            if (wrist == null || index == null || little == null) { _bones = null; return; }
            // Back of the hand at rest: the palm plane's normal, pointing dorsal for this side.
            Vector3 back = Vector3.Cross(index.position - wrist.position, little.position - wrist.position).normalized;
            if (side == HandSide.Left) back = -back;
            for (int i = 0; i < n; i++)
            {
                Transform bone = Bone(i);
                if (bone == null) continue;
                Transform next = i == 0 ? Bone(7) : (bone.childCount > 0 ? bone.GetChild(0) : null);
                Vector3 forwardWorld = next != null ? (next.position - bone.position) : (bone.position - bone.parent.position);
                Quaternion restJoint = Quaternion.LookRotation(forwardWorld.normalized, back);
                _bones[i] = bone;
                _restOffset[i] = Quaternion.Inverse(restJoint) * bone.rotation;
            }
        }

        Transform Bone(int row) { return animator.GetBoneTransform(ToHumanBone(row)); }

        HumanBodyBones ToHumanBone(int row)
        {
            return (HumanBodyBones)Enum.Parse(typeof(HumanBodyBones), HumanoidHandMap.BoneName(side, row));
        }

        void Update()
        {
            if (_client == null) return;
            State = _client.State;
            if (_client.PollLatest(ref _frame) == PollResult.NoFrame) return;
            int h = _frame.FindHand(side);
            if (h < 0) { HasPose = false; return; }
            HandPose hand = _frame.Hand(h);
            Tracking = hand.TrackingState;
            FrameNumber = _frame.FrameNumber;
            HasPose = hand.HasJoints != 0;
            if (!HasPose) return;
            Quaternion spaceRot = trackingSpace != null ? trackingSpace.rotation : Quaternion.identity;
            for (int j = 0; j < Joints.Length; j++)
            {
                Vec3 p; Quat q;
                CoordinateConversion.JointToUnity(ref hand, j, out p, out q);
                Vector3 local = new Vector3(p.X, p.Y, p.Z);
                Joints[j] = new Pose(
                    trackingSpace != null ? trackingSpace.TransformPoint(local) : local,
                    spaceRot * new Quaternion(q.X, q.Y, q.Z, q.W));
            }
            if (_bones == null) return;
            for (int i = 0; i < _bones.Length; i++)
            {
                if (_bones[i] == null) continue;
                Pose joint = Joints[(int)HumanoidHandMap.Joints[i]];
                _bones[i].rotation = joint.rotation * _restOffset[i];
                if (i == 0 && driveWristPosition) _bones[i].position = joint.position;
            }
        }

        void OnDestroy()
        {
            if (_client != null) { _client.Dispose(); _client = null; }
        }
    }
}
#endif
