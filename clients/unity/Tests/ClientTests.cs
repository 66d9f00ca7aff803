// Plain C# tests of the Unity package, compiled with Mono's mcs with every Runtime file but the
// MonoBehaviour (clients/check does this):
//   ClientTests.exe conversion                         known poses through CoordinateConversion
//   ClientTests.exe bad-input <endpoint-without-bridge> no bridge, wrong endpoint, bad source id
//   ClientTests.exe live <endpoint> <source> <out.csv> <ready-file> <timeout-s>
//       waits for the bridge, creates <ready-file>, then writes every frame it receives as CSV
//       (frame, hand, side, joint angles, wrist x y z when present, in wire units) until 2 s pass without
//       one; prints the cost of PollLatest.
// Each mode ends with the line "N passed, N failed" and exits non-zero on a failure.
using System;
using System.Diagnostics;
using System.Globalization;
using System.IO;
using System.Text;
using System.Threading;
using Handbridge;

static class ClientTests
{
    static int passed, failed;

    static void Check(bool ok, string what)
    {
        if (ok) passed++; else { failed++; Console.WriteLine("FAIL: " + what); }
    }

    static bool Near(float a, float b) { return Math.Abs(a - b) < 1e-5f; }
    static bool Near(Vec3 a, Vec3 b) { return Near(a.X, b.X) && Near(a.Y, b.Y) && Near(a.Z, b.Z); }

    static int Main(string[] args)
    {
        CultureInfo.DefaultThreadCurrentCulture = CultureInfo.InvariantCulture;
        Thread.CurrentThread.CurrentCulture = CultureInfo.InvariantCulture;
        string mode = args.Length > 0 ? args[0] : "conversion";
        try
        {
            if (mode == "conversion") Conversion();
            else if (mode == "bad-input") BadInput(args[1]);
            else if (mode == "live") Live(args[1], args[2], args[3], args[4], double.Parse(args[5]));
            else { Console.WriteLine("unknown mode " + mode); return 2; }
        }
        catch (Exception e)
        {
            failed++;
            Console.WriteLine("FAIL: " + mode + " threw " + e);
        }
        Console.WriteLine(string.Format("C# {0}: {1} passed, {2} failed", mode, passed, failed));
        return failed == 0 ? 0 : 1;
    }

    static void Conversion()
    {
        // A point 1 m right, 2 m up, 3 m towards the viewer (right-handed +Z) is 3 m behind in Unity.
        Check(Near(CoordinateConversion.ToUnityPosition(new Vec3(1, 2, 3)), new Vec3(1, 2, -3)), "position mirror");
        // 90 degrees about +Y, right-handed: +X turns to -Z. In Unity (left-handed) the same physical
        // rotation turns +X to +Z (the mirror image of -Z): a -90 degree turn about Unity's +Y.
        float s = (float)Math.Sqrt(0.5);
        Quat rh = new Quat(0, s, 0, s);
        Check(Near(rh.Rotate(new Vec3(1, 0, 0)), new Vec3(0, 0, -1)), "right-handed yaw sanity");
        Quat unity = CoordinateConversion.ToUnityRotation(rh);
        Check(Near(unity.X, 0) && Near(unity.Y, -s) && Near(unity.Z, 0) && Near(unity.W, s), "yaw quaternion " + unity);
        // Unity's Quaternion.Euler(0, -90, 0) * Vector3.right is +Z; our Rotate uses the same algebra.
        Check(Near(unity.Rotate(new Vec3(1, 0, 0)), new Vec3(0, 0, 1)), "yaw in Unity maps +X to +Z");
        // The OpenXR fingertip direction (local -Z, right-handed) becomes local +Z in Unity.
        Quat pitch = new Quat((float)Math.Sin(0.3), 0, 0, (float)Math.Cos(0.3));
        Vec3 tipWire = pitch.Rotate(new Vec3(0, 0, -1));
        Vec3 tipUnity = CoordinateConversion.ToUnityRotation(pitch).Rotate(new Vec3(0, 0, 1));
        Check(Near(tipUnity, CoordinateConversion.ToUnityPosition(tipWire)), "fingertip axis becomes local +Z");
        // Property: converting then rotating equals rotating then converting, for many rotations.
        var rng = new Random(7);
        bool all = true;
        for (int i = 0; i < 1000; i++)
        {
            float x = (float)rng.NextDouble() - 0.5f, y = (float)rng.NextDouble() - 0.5f;
            float z = (float)rng.NextDouble() - 0.5f, w = (float)rng.NextDouble() - 0.5f;
            float n = (float)Math.Sqrt(x * x + y * y + z * z + w * w);
            Quat q = new Quat(x / n, y / n, z / n, w / n);
            Vec3 v = new Vec3((float)rng.NextDouble(), (float)rng.NextDouble(), (float)rng.NextDouble());
            Vec3 a = CoordinateConversion.ToUnityRotation(q).Rotate(CoordinateConversion.ToUnityPosition(v));
            Vec3 b = CoordinateConversion.ToUnityPosition(q.Rotate(v));
            all &= Near(a, b);
        }
        Check(all, "R' M v == M R v for 1000 random rotations");
        Check(HumanoidHandMap.BoneName(HandSide.Left, 4) == "LeftIndexProximal", "bone names");
        Check(HumanoidHandMap.Joints[1] == OpenXRJoint.ThumbMetacarpal, "Unity thumb proximal is OpenXR metacarpal");
        Check(HumanoidHandMap.Joints.Length == HumanoidHandMap.BoneSuffixes.Length, "map rows");
        HandPoseClient.CheckAbi();
        Check(true, "struct sizes match the native library");
    }

    static void BadInput(string deadEndpoint)
    {
        using (var c = HandPoseClient.Connect(deadEndpoint, "synth"))
        {
            Thread.Sleep(300);
            Check(c.State == ConnectionState.Disconnected, "no bridge: state " + c.State);
            var frame = new PoseFrame();
            Check(c.PollLatest(ref frame) == PollResult.NoFrame, "no bridge: no frame");
            Check(!c.TryDequeue(ref frame), "no bridge: empty queue");
            try { c.QueryStatus(300); Check(false, "status without a bridge must throw"); }
            catch (HandbridgeException e) { Check(e.Code == Result.ErrTimeout && e.Message.Contains("no bridge answered"), "status timeout: " + e.Message); }
        }
        try { HandPoseClient.Connect("not an endpoint", "synth"); Check(false, "bad endpoint must throw"); }
        catch (HandbridgeException e) { Check(e.Code == Result.ErrInvalidArgument && e.Message.Contains("not an endpoint"), "bad endpoint: " + e.Message); }
        try { HandPoseClient.Connect(deadEndpoint, "a/b"); Check(false, "bad source must throw"); }
        catch (HandbridgeException e) { Check(e.Code == Result.ErrInvalidArgument && e.Message.Contains("a/b"), "bad source: " + e.Message); }
        try { HandPoseClient.FromConfig("{ mode: ", "synth"); Check(false, "bad JSON5 must throw"); }
        catch (HandbridgeException e) { Check(e.Code == Result.ErrInvalidArgument, "bad JSON5: " + e.Message); }
        var disposed = HandPoseClient.Connect(deadEndpoint, "synth");
        disposed.Dispose();
        disposed.Dispose();
        Check(disposed.State == ConnectionState.Closed, "disposed: closed");
    }

    static void Live(string endpoint, string source, string csvPath, string readyFile, double timeoutS)
    {
        var watch = Stopwatch.StartNew();
        using (var c = HandPoseClient.Connect(endpoint, source, 8192))
        {
            while (c.State != ConnectionState.Connected && watch.Elapsed.TotalSeconds < timeoutS) Thread.Sleep(10);
            Check(c.State == ConnectionState.Connected, "connected within " + timeoutS + " s: " + c.State);
            File.WriteAllText(readyFile, "ready\n");
            var frame = new PoseFrame();
            var csv = new StringBuilder();
            int frames = 0;
            double lastFrameAt = -1;
            double pollNs = double.NaN;
            while (watch.Elapsed.TotalSeconds < timeoutS)
            {
                bool any = false;
                while (c.TryDequeue(ref frame)) { any = true; frames++; AppendCsv(csv, ref frame); }
                double now = watch.Elapsed.TotalSeconds;
                if (any) lastFrameAt = now;
                if (frames > 0 && double.IsNaN(pollNs) && frames > 100) pollNs = TimePollLatest(c);
                if (lastFrameAt > 0 && now - lastFrameAt > 2.0) break;
                Thread.Sleep(1);
            }
            File.WriteAllText(csvPath, csv.ToString());
            Check(frames > 0, "received frames");
            var stats = c.Stats;
            Console.WriteLine(string.Format(
                "C# live: {0} frames (stats: received {1}, dropped {2}, missing {3}, incompatible {4}, malformed {5}); PollLatest {6:F0} ns/call",
                frames, stats.FramesReceived, stats.FramesDropped, stats.FramesMissing, stats.FramesIncompatible, stats.FramesMalformed, pollNs));
            var statuses = c.QueryStatus(2000);
            Check(statuses.Length >= 1 && statuses[0].JointNames.Length > 0, "status with joint names");
            if (statuses.Length > 0) Console.WriteLine("C# live: bridge " + statuses[0].BridgeId + " published " + statuses[0].FramesPublished);
        }
    }

    static double TimePollLatest(HandPoseClient c)
    {
        var frame = new PoseFrame();
        const int calls = 20000;
        var sw = Stopwatch.StartNew();
        for (int i = 0; i < calls; i++) c.PollLatest(ref frame);
        return sw.Elapsed.TotalMilliseconds * 1e6 / calls;
    }

    static void AppendCsv(StringBuilder csv, ref PoseFrame frame)
    {
        for (int h = 0; h < frame.HandCount; h++)
        {
            HandPose hand = frame.Hand(h);
            csv.Append(frame.FrameNumber).Append(',').Append(h).Append(',').Append(hand.Side);
            for (int j = 0; j < hand.JointAngleCount; j++) csv.Append(',').Append(hand.JointAngle(j).ToString("R"));
            Vec3 p; Quat q;
            if (hand.Wrist(out p, out q))
                csv.Append(',').Append(p.X.ToString("R")).Append(',').Append(p.Y.ToString("R")).Append(',').Append(p.Z.ToString("R"));
            csv.Append('\n');
        }
    }
}
