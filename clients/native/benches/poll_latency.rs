//! Cost of polling the latest pose frame through the C ABI while a publisher streams frames at
//! 240 Hz over Zenoh on loopback, as a game thread would. Prints nanoseconds per call.
//!
//!   cargo bench --bench poll_latency            (release profile)

use std::time::{Duration, Instant};

use handbridge::ffi::*;
use handbridge::proto::{HandPose, HandPoseFrame, Pose};
use handbridge::types::*;
use prost::Message;
use zenoh::Wait;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn frame(n: u64) -> Vec<u8> {
    let hand = HandPose {
        side: 2,
        state: 1,
        labeling_method: 1,
        marker_positions_m: vec![0.1; 57],
        marker_valid: vec![true; 19],
        joint_angles_rad: vec![0.2; 21],
        wrist: Some(Pose {
            position_m: vec![0.0, 1.0, 0.0],
            orientation_xyzw: vec![0.0, 0.0, 0.0, 1.0],
        }),
        joint_positions_m: vec![0.05; 78],
        joint_orientations_xyzw: vec![0.5; 104],
        ik_residual_mm: 1.0,
        ik_iterations: 3,
    };
    HandPoseFrame {
        schema_version: 1,
        source_id: "bench".into(),
        frame_number: n,
        hands: vec![hand.clone(), hand],
        ..Default::default()
    }
    .encode_to_vec()
}

fn main() {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"peer\"").unwrap();
    config
        .insert_json5("listen/endpoints", &format!("[\"{endpoint}\"]"))
        .unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let publisher_session = zenoh::open(config).wait().unwrap();
    let publisher = publisher_session
        .declare_publisher("handtrack/v1/poses/bench")
        .wait()
        .unwrap();

    let c_endpoint = std::ffi::CString::new(endpoint).unwrap();
    let mut session = std::ptr::null_mut();
    let mut sub = std::ptr::null_mut();
    unsafe {
        assert_eq!(
            hb_session_open_endpoint(c_endpoint.as_ptr(), &mut session),
            hb_result::HB_OK
        );
        assert_eq!(
            hb_subscribe(session, c"bench".as_ptr(), 0, &mut sub),
            hb_result::HB_OK
        );
    }
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop_pub = stop.clone();
    let streamer = std::thread::spawn(move || {
        let mut n = 0u64;
        while !stop_pub.load(std::sync::atomic::Ordering::Relaxed) {
            n += 1;
            publisher.put(frame(n)).wait().unwrap();
            std::thread::sleep(Duration::from_micros(1_000_000 / 240));
        }
        n
    });
    let mut out = hb_pose_frame::default();
    let deadline = Instant::now() + Duration::from_secs(10);
    while unsafe { hb_subscriber_poll_latest(sub, &mut out) } == hb_result::HB_NO_FRAME {
        assert!(Instant::now() < deadline, "no frame arrived within 10 s");
        std::thread::sleep(Duration::from_millis(10));
    }
    // 480 rounds of 1000 calls, one round per 240 Hz period (2 s), so frames keep arriving
    // (and taking the lock) while the game thread polls, as in an engine.
    let mut samples = Vec::new();
    let mut new_frames = 0u32;
    for _round in 0..480 {
        let calls = 1_000;
        let t0 = Instant::now();
        for _ in 0..calls {
            let r = unsafe { hb_subscriber_poll_latest(sub, std::hint::black_box(&mut out)) };
            new_frames += (r == hb_result::HB_OK) as u32;
        }
        samples.push(t0.elapsed().as_nanos() as f64 / calls as f64);
        std::thread::sleep(Duration::from_micros(1_000_000 / 240));
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let published = streamer.join().unwrap();
    samples.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let mut worst = 0u128;
    for _ in 0..10_000 {
        let t0 = Instant::now();
        unsafe { hb_subscriber_poll_latest(sub, &mut out) };
        worst = worst.max(t0.elapsed().as_nanos());
    }
    println!(
        "hb_subscriber_poll_latest ({} B frame, 240 Hz stream, {} frames published, {} new while \
         polling): median {:.0} ns/call, best {:.0}, worst round {:.0}; slowest single call of \
         10000: {} ns",
        hb_pose_frame_size(),
        published,
        new_frames,
        samples[samples.len() / 2],
        samples[0],
        samples[samples.len() - 1],
        worst
    );
    unsafe {
        hb_subscriber_close(sub);
        hb_session_close(session);
    }
}
