//! The C ABI over real Zenoh on loopback, against a stand-in bridge written here with the zenoh
//! crate (liveliness token, status queryable, pose publisher): states, polling, status, bad input.

use std::ffi::{CStr, CString};
use std::ptr::null_mut;
use std::time::{Duration, Instant};

use handbridge::ffi::*;
use handbridge::proto::{BridgeStatus, HandPose, HandPoseFrame};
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

struct Bridge {
    session: zenoh::Session,
    token: Option<zenoh::liveliness::LivelinessToken>,
    _status: zenoh::query::Queryable<()>,
    publisher: zenoh::pubsub::Publisher<'static>,
}

impl Bridge {
    fn start(port: u16, alive_key: &str, status_version: u32) -> Bridge {
        let mut config = zenoh::Config::default();
        config.insert_json5("mode", "\"peer\"").unwrap();
        config
            .insert_json5("listen/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
            .unwrap();
        config
            .insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        config
            .insert_json5("scouting/gossip/enabled", "false")
            .unwrap();
        let session = zenoh::open(config).wait().unwrap();
        let token = session
            .liveliness()
            .declare_token(alive_key.to_owned())
            .wait()
            .unwrap();
        let status = BridgeStatus {
            schema_version: status_version,
            bridge_id: "test".into(),
            marker_names: vec!["WRA".into(), "WRB".into()],
            joint_names: (0..21).map(|i| format!("j{i}")).collect(),
            frames_published: 7,
            ..Default::default()
        }
        .encode_to_vec();
        let queryable = session
            .declare_queryable("handtrack/v1/status/test")
            .callback(move |q| {
                let _ = q.reply("handtrack/v1/status/test", status.clone()).wait();
            })
            .wait()
            .unwrap();
        let publisher = session
            .declare_publisher("handtrack/v1/poses/glove")
            .wait()
            .unwrap();
        Bridge {
            session,
            token: Some(token),
            _status: queryable,
            publisher,
        }
    }

    fn publish(&self, n: u64, schema_version: u32) {
        let hand = HandPose {
            side: 2,
            joint_angles_rad: vec![n as f32 * 0.01; 21],
            ..Default::default()
        };
        let frame = HandPoseFrame {
            schema_version,
            source_id: "glove".into(),
            frame_number: n,
            hands: vec![hand],
            ..Default::default()
        };
        self.publisher.put(frame.encode_to_vec()).wait().unwrap();
    }
}

struct Client {
    session: *mut hb_session,
    sub: *mut hb_subscriber,
}

impl Client {
    fn connect(port: u16, queue: u32) -> Client {
        let endpoint = CString::new(format!("tcp/127.0.0.1:{port}")).unwrap();
        let (mut session, mut sub) = (null_mut(), null_mut());
        unsafe {
            assert_eq!(
                hb_session_open_endpoint(endpoint.as_ptr(), &mut session),
                hb_result::HB_OK
            );
            assert_eq!(
                hb_subscribe(session, c"glove".as_ptr(), queue, &mut sub),
                hb_result::HB_OK
            );
        }
        Client { session, sub }
    }

    fn state(&self) -> hb_connection_state {
        unsafe { hb_session_state(self.session) }
    }

    fn wait_state(&self, want: hb_connection_state, timeout: Duration) -> bool {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if self.state() == want {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    fn stats(&self) -> hb_subscriber_stats {
        let mut s = hb_subscriber_stats::default();
        assert_eq!(
            unsafe { hb_subscriber_get_stats(self.sub, &mut s) },
            hb_result::HB_OK
        );
        s
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        unsafe {
            hb_subscriber_close(self.sub);
            hb_session_close(self.session);
        }
    }
}

fn last_error() -> String {
    unsafe { CStr::from_ptr(hb_last_error_message()) }
        .to_string_lossy()
        .into_owned()
}

#[test]
fn frames_states_and_status_over_loopback() {
    let port = free_port();
    let client = Client::connect(port, 64);
    assert_eq!(client.state(), hb_connection_state::HB_STATE_DISCONNECTED);
    let mut frame = hb_pose_frame::default();
    assert_eq!(
        unsafe { hb_subscriber_poll_latest(client.sub, &mut frame) },
        hb_result::HB_NO_FRAME
    );

    let mut bridge = Bridge::start(port, "handtrack/v1/alive/bridge/test", 1);
    assert!(client.wait_state(
        hb_connection_state::HB_STATE_CONNECTED,
        Duration::from_secs(10)
    ));
    std::thread::sleep(Duration::from_millis(200)); // let the subscription reach the bridge
    for n in 1..=50 {
        bridge.publish(n, 1);
    }
    let t0 = Instant::now();
    while client.stats().frames_received < 50 && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let stats = client.stats();
    assert_eq!(
        (
            stats.frames_received,
            stats.frames_missing,
            stats.last_frame_number
        ),
        (50, 0, 50)
    );

    assert_eq!(
        unsafe { hb_subscriber_poll_latest(client.sub, &mut frame) },
        hb_result::HB_OK
    );
    assert_eq!(
        (frame.frame_number, frame.sequence, frame.hand_count),
        (50, 50, 1)
    );
    assert_eq!(frame.hands[0].joint_angles_rad[20], 50.0 * 0.01);
    assert_eq!(name_str(&frame.source_id), "glove");
    assert!(frame.client_receive_ns > 0);
    assert_eq!(
        unsafe { hb_subscriber_poll_latest(client.sub, &mut frame) },
        hb_result::HB_NO_NEW_FRAME
    );
    let mut numbers = Vec::new();
    while unsafe { hb_subscriber_poll_next(client.sub, &mut frame) } == hb_result::HB_OK {
        numbers.push(frame.frame_number);
    }
    assert_eq!(numbers, (1..=50).collect::<Vec<_>>());

    let mut statuses = [hb_bridge_status::default(); 2];
    let mut count = 0usize;
    let r = unsafe {
        hb_session_query_status(client.session, 2000, statuses.as_mut_ptr(), 2, &mut count)
    };
    assert_eq!(r, hb_result::HB_OK, "{}", last_error());
    assert_eq!(
        (count, statuses[0].joint_count, statuses[0].frames_published),
        (1, 21, 7)
    );
    assert_eq!(name_str(&statuses[0].marker_names[1]), "WRB");

    // A frame of a newer schema: incompatible until a compatible one arrives.
    bridge.publish(51, 2);
    assert!(client.wait_state(
        hb_connection_state::HB_STATE_INCOMPATIBLE,
        Duration::from_secs(5)
    ));
    assert_eq!(client.stats().frames_incompatible, 1);
    bridge.publish(52, 1);
    assert!(client.wait_state(
        hb_connection_state::HB_STATE_CONNECTED,
        Duration::from_secs(5)
    ));
    assert_eq!(client.stats().frames_missing, 1); // 51 was never accepted

    // The bridge goes away: reconnecting, and the last frame stays readable.
    bridge.token.take();
    assert!(client.wait_state(
        hb_connection_state::HB_STATE_RECONNECTING,
        Duration::from_secs(5)
    ));
    assert_eq!(
        unsafe { hb_subscriber_poll_latest(client.sub, &mut frame) },
        hb_result::HB_OK
    );
    assert_eq!(frame.frame_number, 52);
    bridge.session.close().wait().unwrap();
}

#[test]
fn a_bridge_of_a_newer_version_reads_incompatible() {
    let port = free_port();
    let _bridge = Bridge::start(port, "handtrack/v2/alive/bridge/test", 2);
    let client = Client::connect(port, 0);
    assert!(client.wait_state(
        hb_connection_state::HB_STATE_INCOMPATIBLE,
        Duration::from_secs(10)
    ));
    std::thread::sleep(Duration::from_millis(200));
    let mut statuses = [hb_bridge_status::default(); 1];
    let mut count = 0usize;
    let r = unsafe {
        hb_session_query_status(client.session, 2000, statuses.as_mut_ptr(), 1, &mut count)
    };
    assert_eq!(r, hb_result::HB_ERR_INCOMPATIBLE);
    assert!(last_error().contains("newer"), "{}", last_error());
    let mut frame = hb_pose_frame::default();
    assert_eq!(
        unsafe { hb_subscriber_poll_next(client.sub, &mut frame) },
        hb_result::HB_NO_FRAME
    );
}

#[test]
fn bad_input_returns_codes_with_messages() {
    let mut session = null_mut();
    unsafe {
        assert_eq!(
            hb_session_open_endpoint(std::ptr::null(), &mut session),
            hb_result::HB_ERR_NULL_ARGUMENT
        );
        assert!(last_error().contains("endpoint"));
        assert_eq!(
            hb_session_open_endpoint(c"tcp/127.0.0.1:1".as_ptr(), std::ptr::null_mut()),
            hb_result::HB_ERR_NULL_ARGUMENT
        );
        assert_eq!(
            hb_session_open_endpoint(c"nonsense".as_ptr(), &mut session),
            hb_result::HB_ERR_INVALID_ARGUMENT
        );
        assert!(session.is_null());
        assert!(last_error().contains("nonsense"), "{}", last_error());
        assert_eq!(
            hb_session_open_config(c"{ mode: ".as_ptr(), &mut session),
            hb_result::HB_ERR_INVALID_ARGUMENT
        );
        let bad_utf8 = [0xffu8, 0xfe, 0];
        assert_eq!(
            hb_session_open_config(bad_utf8.as_ptr().cast(), &mut session),
            hb_result::HB_ERR_INVALID_ARGUMENT
        );
        let mut frame = hb_pose_frame::default();
        assert_eq!(
            hb_subscriber_poll_latest(std::ptr::null(), &mut frame),
            hb_result::HB_ERR_NULL_ARGUMENT
        );
        assert_eq!(
            hb_session_state(std::ptr::null()),
            hb_connection_state::HB_STATE_CLOSED
        );
        hb_session_close(null_mut());
        hb_subscriber_close(null_mut());

        let port = free_port();
        let config = CString::new(format!(
            "{{ mode: 'peer', connect: {{ endpoints: ['tcp/127.0.0.1:{port}'] }}, listen: {{ endpoints: [] }}, \
             scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }} }}"
        ))
        .unwrap();
        assert_eq!(
            hb_session_open_config(config.as_ptr(), &mut session),
            hb_result::HB_OK,
            "{}",
            last_error()
        );
        let mut sub = null_mut();
        assert_eq!(
            hb_subscribe(session, c"a/b".as_ptr(), 0, &mut sub),
            hb_result::HB_ERR_INVALID_ARGUMENT
        );
        assert!(last_error().contains("a/b"));
        assert_eq!(
            hb_subscribe(session, c"glove".as_ptr(), 0, &mut sub),
            hb_result::HB_OK
        );
        let mut count = 0usize;
        let mut statuses = [hb_bridge_status::default(); 1];
        assert_eq!(
            hb_session_query_status(session, 200, statuses.as_mut_ptr(), 1, &mut count),
            hb_result::HB_ERR_TIMEOUT
        );
        assert_eq!(
            hb_session_query_status(session, 200, std::ptr::null_mut(), 1, &mut count),
            hb_result::HB_ERR_NULL_ARGUMENT
        );
        hb_session_close(session);
        assert_eq!(
            hb_subscriber_state(sub),
            hb_connection_state::HB_STATE_CLOSED
        );
        assert_eq!(
            hb_subscriber_poll_latest(sub, &mut frame),
            hb_result::HB_NO_FRAME
        );
        hb_subscriber_close(sub);
        let name = CStr::from_ptr(hb_result_name(hb_result::HB_ERR_TIMEOUT as i32));
        assert_eq!(name.to_str().unwrap(), "HB_ERR_TIMEOUT");
    }
}
