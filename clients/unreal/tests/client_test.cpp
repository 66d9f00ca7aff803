// Tests of the C++ wrapper, built with the system compiler against the native library
// (clients/check does this):
//   client_test conversion                          known poses through the Unreal conversion
//   client_test bad-input <endpoint-without-bridge>  no bridge, wrong endpoint, bad source id
//   client_test live <endpoint> <source> <out.csv> <ready-file> <timeout-s>
//       waits for the bridge, creates <ready-file>, then writes every frame it receives as CSV
//       (frame, hand, side, joint angles, wrist x y z when present, wire units) until 2 s pass without one.
// Each mode ends with the line "N passed, N failed" and exits non-zero on a failure.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <thread>

#include "handbridge/handbridge.hpp"

namespace {

int passed = 0, failed = 0;

void expect(bool ok, const std::string& what) {
  if (ok) {
    ++passed;
  } else {
    ++failed;
    std::printf("FAIL: %s\n", what.c_str());
  }
}

bool near(double a, double b, double tol = 1e-5) { return std::fabs(a - b) < tol; }
bool near(const handbridge::UeVector& a, const handbridge::UeVector& b, double tol = 1e-4) {
  return near(a.x, b.x, tol) && near(a.y, b.y, tol) && near(a.z, b.z, tol);
}

// v rotated by q = (x, y, z, w): v + 2w (q x v) + 2 q x (q x v). Handedness-agnostic algebra.
template <class V>
V rotate(double qx, double qy, double qz, double qw, V v) {
  double cx = qy * v.z - qz * v.y, cy = qz * v.x - qx * v.z, cz = qx * v.y - qy * v.x;
  double dx = qy * cz - qz * cy, dy = qz * cx - qx * cz, dz = qx * cy - qy * cx;
  return V{v.x + 2 * (qw * cx + dx), v.y + 2 * (qw * cy + dy), v.z + 2 * (qw * cz + dz)};
}

void conversion() {
  using namespace handbridge;
  // 1 m right, 2 m up, 3 m towards the viewer (wire +Z) is 300 cm behind (-X) in Unreal.
  const float p[3] = {1.f, 2.f, 3.f};
  expect(near(to_unreal_position(p), UeVector{-300, 100, 200}), "position (1,2,3) m -> (-300,100,200) cm");
  // 90 degrees about wire +Y (up): +X (right) turns to -Z, Unreal's forward. In Unreal that is a
  // turn about +Z (up) taking +Y (right) to +X (forward).
  const float s = std::sqrt(0.5f);
  const float yaw[4] = {0.f, s, 0.f, s};
  UeQuat q = to_unreal_rotation(yaw);
  UeVector right{0, 1, 0};
  expect(near(rotate(q.x, q.y, q.z, q.w, right), UeVector{1, 0, 0}), "yaw maps right to forward");
  expect(near(q.x, 0) && near(q.y, 0) && near(std::fabs(q.z), s) && near(std::fabs(q.w), s), "yaw is about Unreal Z");
  // Property: converting then rotating equals rotating then converting.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  bool all = true;
  for (int i = 0; i < 1000; ++i) {
    float r[4] = {u(rng), u(rng), u(rng), u(rng)};
    float n = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
    for (float& c : r) c /= n;
    float v[3] = {u(rng), u(rng), u(rng)};
    UeQuat qu = to_unreal_rotation(r);
    UeVector a = rotate(qu.x, qu.y, qu.z, qu.w, to_unreal_position(v));
    struct W { double x, y, z; } rv = rotate(r[0], r[1], r[2], r[3], W{v[0], v[1], v[2]});
    const float rvf[3] = {float(rv.x), float(rv.y), float(rv.z)};
    all = all && near(a, to_unreal_position(rvf), 1e-3);
  }
  expect(all, "R' M v == M R v for 1000 random rotations");
  hb_hand_pose hand{};
  hand.joint_positions_m[3 * 7 + 2] = 0.5f;  // index proximal, 0.5 m along wire +Z
  hand.joint_orientations_xyzw[4 * 7 + 3] = 1.f;
  UeVector jp;
  UeQuat jq;
  joint_to_unreal(hand, 7, jp, jq);
  expect(near(jp, UeVector{-50, 0, 0}) && near(std::fabs(jq.w), 1), "joint 7 in Unreal");
  bool threw = false;
  try {
    joint_to_unreal(hand, 26, jp, jq);
  } catch (const Error& e) {
    threw = e.code() == HB_ERR_INVALID_ARGUMENT;
  }
  expect(threw, "joint index 26 is rejected");
  Session::check_abi();
  expect(true, "struct sizes match the native library");
}

void bad_input(const std::string& dead) {
  using namespace handbridge;
  {
    Session session = Session::open_endpoint(dead);
    Subscriber sub = session.subscribe("synth");
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    expect(session.state() == HB_STATE_DISCONNECTED, "no bridge: disconnected");
    hb_pose_frame frame{};
    expect(sub.poll_latest(frame) == Poll::NoFrame, "no bridge: no frame");
    try {
      session.query_status(300);
      expect(false, "status without a bridge must throw");
    } catch (const Error& e) {
      expect(e.code() == HB_ERR_TIMEOUT, std::string("status timeout: ") + e.what());
    }
  }
  auto throws_with = [](auto fn, hb_result code, const char* text) {
    try {
      fn();
    } catch (const Error& e) {
      return e.code() == code && std::strstr(e.what(), text) != nullptr;
    }
    return false;
  };
  expect(throws_with([] { Session::open_endpoint("not an endpoint"); }, HB_ERR_INVALID_ARGUMENT, "not an endpoint"),
         "bad endpoint");
  expect(throws_with([&] { Session::open_endpoint(dead).subscribe("a/b"); }, HB_ERR_INVALID_ARGUMENT, "a/b"),
         "bad source id");
  expect(throws_with([] { Session::open_config("{ mode: "); }, HB_ERR_INVALID_ARGUMENT, "JSON5"), "bad JSON5");
  hb_session* none = nullptr;
  expect(hb_session_open_endpoint(nullptr, &none) == HB_ERR_NULL_ARGUMENT && none == nullptr, "NULL endpoint");
  expect(hb_subscriber_poll_latest(nullptr, nullptr) == HB_ERR_NULL_ARGUMENT, "NULL subscriber");
  expect(hb_session_state(nullptr) == HB_STATE_CLOSED, "NULL session state");
}

void live(const std::string& endpoint, const std::string& source, const std::string& csv_path,
          const std::string& ready, double timeout_s) {
  using namespace handbridge;
  using clock = std::chrono::steady_clock;
  auto t0 = clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(clock::now() - t0).count(); };
  Session session = Session::open_endpoint(endpoint);
  Subscriber sub = session.subscribe(source, 8192);
  while (session.state() != HB_STATE_CONNECTED && elapsed() < timeout_s) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  expect(session.state() == HB_STATE_CONNECTED, "connected");
  std::ofstream(ready) << "ready\n";
  std::FILE* csv = std::fopen(csv_path.c_str(), "w");
  hb_pose_frame frame{};
  long frames = 0;
  double last = -1, poll_ns = NAN;
  while (elapsed() < timeout_s) {
    bool any = false;
    while (sub.poll_next(frame)) {
      any = true;
      ++frames;
      for (unsigned h = 0; h < frame.hand_count; ++h) {
        const hb_hand_pose& hand = frame.hands[h];
        std::fprintf(csv, "%llu,%u,%d", static_cast<unsigned long long>(frame.frame_number), h, hand.side);
        for (unsigned j = 0; j < hand.joint_angle_count; ++j) std::fprintf(csv, ",%.9g", hand.joint_angles_rad[j]);
        if (hand.has_wrist) {
          for (float c : hand.wrist_position_m) std::fprintf(csv, ",%.9g", c);
        }
        std::fputc('\n', csv);
      }
    }
    double now = elapsed();
    if (any) last = now;
    if (frames > 100 && std::isnan(poll_ns)) {
      hb_pose_frame f{};
      const int calls = 20000;
      auto a = clock::now();
      for (int i = 0; i < calls; ++i) sub.poll_latest(f);
      poll_ns = std::chrono::duration<double, std::nano>(clock::now() - a).count() / calls;
    }
    if (last > 0 && now - last > 2.0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::fclose(csv);
  expect(frames > 0, "received frames");
  hb_subscriber_stats st = sub.stats();
  std::printf("C++ live: %ld frames (stats: received %llu, dropped %llu, missing %llu, incompatible %llu, "
              "malformed %llu); poll_latest %.0f ns/call\n",
              frames, (unsigned long long)st.frames_received, (unsigned long long)st.frames_dropped,
              (unsigned long long)st.frames_missing, (unsigned long long)st.frames_incompatible,
              (unsigned long long)st.frames_malformed, poll_ns);
  auto statuses = session.query_status(2000);
  expect(!statuses.empty() && statuses[0].joint_count > 0, "status with joint names");
  if (!statuses.empty()) {
    std::printf("C++ live: bridge %s published %llu\n", reinterpret_cast<const char*>(statuses[0].bridge_id),
                (unsigned long long)statuses[0].frames_published);
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::string mode = argc > 1 ? argv[1] : "conversion";
  try {
    if (mode == "conversion") {
      conversion();
    } else if (mode == "bad-input" && argc > 2) {
      bad_input(argv[2]);
    } else if (mode == "live" && argc > 6) {
      live(argv[2], argv[3], argv[4], argv[5], std::stod(argv[6]));
    } else {
      std::printf("usage: client_test conversion | bad-input ENDPOINT | live ENDPOINT SOURCE CSV READY TIMEOUT\n");
      return 2;
    }
  } catch (const std::exception& e) {
    ++failed;
    std::printf("FAIL: %s threw %s\n", mode.c_str(), e.what());
  }
  std::printf("C++ %s: %d passed, %d failed\n", mode.c_str(), passed, failed);
  return failed == 0 ? 0 : 1;
}
