// Minimal example: connect to a bridge, print the state and the right hand's index fingertip in
// Unreal coordinates (cm, left-handed, Z up) at about 60 Hz, as a game tick would.
//   print_poses [endpoint] [source_id] [seconds]
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>

#include "handbridge/handbridge.hpp"

int main(int argc, char** argv) {
  const std::string endpoint = argc > 1 ? argv[1] : "tcp/127.0.0.1:7447";
  const std::string source = argc > 2 ? argv[2] : "*";
  const double seconds = argc > 3 ? std::stod(argv[3]) : 10.0;
  try {
    handbridge::Session session = handbridge::Session::open_endpoint(endpoint);
    handbridge::Subscriber poses = session.subscribe(source);
    hb_pose_frame frame{};
    int last_state = -1;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
      if (poses.poll_latest(frame) == handbridge::Poll::NewFrame) {
        int h = handbridge::find_hand(frame, HB_SIDE_RIGHT);
        if (h >= 0 && frame.hands[h].has_joints) {
          handbridge::UeVector tip;
          handbridge::UeQuat rot;
          handbridge::joint_to_unreal(frame.hands[h], 10 /* index tip */, tip, rot);
          std::printf("frame %llu: right index tip at (%.1f, %.1f, %.1f) cm\n",
                      static_cast<unsigned long long>(frame.frame_number), tip.x, tip.y, tip.z);
        }
      }
      const int state = session.state();
      if (state != last_state) {  // disconnected, connected, reconnecting, incompatible, closed
        const char* names[] = {"disconnected", "connected", "reconnecting", "incompatible", "closed"};
        std::printf("bridge: %s\n", names[state]);
        last_state = state;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(16));
    }
  } catch (const handbridge::Error& e) {
    std::fprintf(stderr, "handbridge: %s\n", e.what());
    return 1;
  }
  return 0;
}
