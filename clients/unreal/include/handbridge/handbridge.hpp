// handbridge.hpp: header-only C++17 wrapper over the handbridge C ABI (handbridge.h), with the
// conversion from the wire's frame to Unreal Engine's.
//
// The wire: metres, the tracker's right-handed world frame with +Y up (OptiTrack/OpenXR),
// quaternions (x, y, z, w) from joint-local to world. Unreal: centimetres, left-handed, +Z up,
// +X forward, +Y right. As in Unreal's own OpenXR plugin, the forward direction is the wire's -Z:
//   position (x, y, z) m   -> (-z, x, y) * 100 cm
//   rotation (x, y, z, w)  -> (-z, x, y, -w)     (the same rotation as (z, -x, -y, w))
// The mapping has determinant -1 (a mirror), which is what turns right-handed into left-handed.
//
// Errors: every failing call throws handbridge::Error (code + the library's message); polling
// never throws for "nothing new" and never blocks, so call it once per game frame.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "handbridge.h"

namespace handbridge {

/// A failed call: the hb_result code and the library's message.
class Error : public std::runtime_error {
 public:
  Error(hb_result code, const std::string& message) : std::runtime_error(message), code_(code) {}
  hb_result code() const noexcept { return code_; }

 private:
  hb_result code_;
};

inline void check(hb_result code) {
  if (code < 0) {
    throw Error(code, std::string(hb_result_name(code)) + ": " + hb_last_error_message());
  }
}

/// What poll_latest found.
enum class Poll { NewFrame, SameFrame, NoFrame };

/// The pose stream of one source. Move-only; closes on destruction.
class Subscriber {
 public:
  explicit Subscriber(hb_subscriber* handle) noexcept : handle_(handle) {}
  Subscriber(Subscriber&& other) noexcept : handle_(std::exchange(other.handle_, nullptr)) {}
  Subscriber& operator=(Subscriber&& other) noexcept {
    if (this != &other) {
      hb_subscriber_close(handle_);
      handle_ = std::exchange(other.handle_, nullptr);
    }
    return *this;
  }
  Subscriber(const Subscriber&) = delete;
  Subscriber& operator=(const Subscriber&) = delete;
  ~Subscriber() { hb_subscriber_close(handle_); }

  /// Copies the latest frame into `frame` (untouched on NoFrame). Non-blocking, no allocation.
  Poll poll_latest(hb_pose_frame& frame) const {
    hb_result r = hb_subscriber_poll_latest(handle_, &frame);
    check(r);
    return r == HB_OK ? Poll::NewFrame : r == HB_NO_NEW_FRAME ? Poll::SameFrame : Poll::NoFrame;
  }

  /// Moves the oldest queued frame into `frame`; false when none is queued.
  bool poll_next(hb_pose_frame& frame) const {
    hb_result r = hb_subscriber_poll_next(handle_, &frame);
    check(r);
    return r == HB_OK;
  }

  hb_subscriber_stats stats() const {
    hb_subscriber_stats s{};
    check(hb_subscriber_get_stats(handle_, &s));
    return s;
  }

  hb_connection_state state() const noexcept { return hb_subscriber_state(handle_); }

 private:
  hb_subscriber* handle_;
};

/// A Zenoh session to the bridges. Move-only; closes on destruction.
class Session {
 public:
  /// Connects to an endpoint such as "tcp/127.0.0.1:7447"; succeeds with no bridge there yet.
  static Session open_endpoint(const std::string& endpoint) {
    check_abi();
    hb_session* s = nullptr;
    check(hb_session_open_endpoint(endpoint.c_str(), &s));
    return Session(s);
  }

  /// Opens the session from a Zenoh JSON5 configuration string.
  static Session open_config(const std::string& json5) {
    check_abi();
    hb_session* s = nullptr;
    check(hb_session_open_config(json5.c_str(), &s));
    return Session(s);
  }

  /// Throws when this header's struct layouts differ from the loaded library's.
  static void check_abi() {
    if (hb_pose_frame_size() != sizeof(hb_pose_frame) ||
        hb_bridge_status_size() != sizeof(hb_bridge_status) ||
        hb_subscriber_stats_size() != sizeof(hb_subscriber_stats)) {
      throw Error(HB_ERR_INCOMPATIBLE, "handbridge.h does not match the loaded library");
    }
  }

  Session(Session&& other) noexcept : handle_(std::exchange(other.handle_, nullptr)) {}
  Session& operator=(Session&& other) noexcept {
    if (this != &other) {
      hb_session_close(handle_);
      handle_ = std::exchange(other.handle_, nullptr);
    }
    return *this;
  }
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
  ~Session() { hb_session_close(handle_); }

  hb_connection_state state() const noexcept { return hb_session_state(handle_); }

  /// Subscribes to a source ("*": every source); queue_capacity > 0 enables poll_next.
  Subscriber subscribe(const std::string& source_id, unsigned queue_capacity = 0) const {
    hb_subscriber* sub = nullptr;
    check(hb_subscribe(handle_, source_id.c_str(), queue_capacity, &sub));
    return Subscriber(sub);
  }

  /// Every bridge's status (blocks up to timeout_ms: not for the game thread's tick).
  std::vector<hb_bridge_status> query_status(unsigned timeout_ms, std::size_t capacity = 4) const {
    std::vector<hb_bridge_status> out(capacity);
    std::size_t count = 0;
    check(hb_session_query_status(handle_, timeout_ms, out.data(), out.size(), &count));
    out.resize(count);
    return out;
  }

 private:
  explicit Session(hb_session* handle) noexcept : handle_(handle) {}
  hb_session* handle_;
};

/// A vector in Unreal's frame (centimetres, left-handed, Z up); FVector(x, y, z) in the engine.
struct UeVector {
  double x, y, z;
};
/// A quaternion in Unreal's frame; FQuat(x, y, z, w) in the engine.
struct UeQuat {
  double x, y, z, w;
};

/// A wire position (metres, right-handed, Y up) in Unreal's frame (centimetres).
inline UeVector to_unreal_position(const float p[3]) {
  return {-100.0 * p[2], 100.0 * p[0], 100.0 * p[1]};
}

/// A wire rotation (x, y, z, w; right-handed) as the same physical rotation in Unreal's frame.
inline UeQuat to_unreal_rotation(const float q[4]) { return {-q[2], q[0], q[1], -q[3]}; }

/// OpenXR joint `j` (0..25, XR_EXT_hand_tracking order) of a hand, in Unreal's frame.
inline void joint_to_unreal(const hb_hand_pose& hand, int j, UeVector& position, UeQuat& rotation) {
  if (j < 0 || j >= static_cast<int>(HB_OPENXR_JOINT_COUNT)) {
    throw Error(HB_ERR_INVALID_ARGUMENT, "OpenXR joint index " + std::to_string(j) + " not in 0..25");
  }
  position = to_unreal_position(&hand.joint_positions_m[3 * j]);
  rotation = to_unreal_rotation(&hand.joint_orientations_xyzw[4 * j]);
}

/// The index of the hand of a side (HB_SIDE_LEFT/RIGHT) in a frame, or -1.
inline int find_hand(const hb_pose_frame& frame, hb_side side) {
  for (unsigned i = 0; i < frame.hand_count; ++i) {
    if (frame.hands[i].side == side) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace handbridge
