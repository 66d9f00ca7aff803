//! The C ABI (declared in include/handbridge.h). Every function catches panics and turns every
//! failure into an hb_result; hb_last_error_message() gives the text of the last failure on the
//! calling thread. Handles are opaque pointers owned by the caller until the matching close.
#![allow(non_camel_case_types)]

use std::cell::RefCell;
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Duration;

use crate::client::{Client, Error, PoseSubscriber};
use crate::types::*;

/// An open Zenoh session to the bridges (opaque).
pub struct hb_session(Client);

/// The pose stream of one source (opaque).
pub struct hb_subscriber(PoseSubscriber);

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_last_error(message: &str) {
    let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|slot| *slot.borrow_mut() = text);
}

/// Runs `body`, turning an Err or a panic into its code and the thread's last error message.
fn guarded(body: impl FnOnce() -> Result<hb_result, Error>) -> hb_result {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(code)) => code,
        Ok(Err(err)) => {
            set_last_error(&err.message);
            err.code
        }
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            set_last_error(&format!("internal error (please report): {what}"));
            hb_result::HB_ERR_INTERNAL
        }
    }
}

fn null(name: &str) -> Error {
    Error::new(
        hb_result::HB_ERR_NULL_ARGUMENT,
        format!("argument {name} is NULL"),
    )
}

/// SAFETY: `ptr` is NULL or a NUL-terminated string valid for the call.
unsafe fn text<'a>(ptr: *const c_char, name: &str) -> Result<&'a str, Error> {
    if ptr.is_null() {
        return Err(null(name));
    }
    CStr::from_ptr(ptr).to_str().map_err(|e| {
        Error::new(
            hb_result::HB_ERR_INVALID_ARGUMENT,
            format!("argument {name} is not UTF-8: {e}"),
        )
    })
}

/// SAFETY: `ptr` is NULL or valid for writes of T.
unsafe fn writable<'a, T>(ptr: *mut T, name: &str) -> Result<&'a mut T, Error> {
    ptr.as_mut().ok_or_else(|| null(name))
}

/// SAFETY: `ptr` is NULL or a live handle from this library.
unsafe fn handle<'a, T>(ptr: *const T, name: &str) -> Result<&'a T, Error> {
    ptr.as_ref().ok_or_else(|| null(name))
}

/// The library version, e.g. "0.1.0" (static string).
#[no_mangle]
pub extern "C" fn hb_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// The wire schema version this library decodes (HB_SCHEMA_VERSION).
#[no_mangle]
pub extern "C" fn hb_schema_version() -> u32 {
    HB_SCHEMA_VERSION
}

/// sizeof(hb_pose_frame) as compiled into the library; bindings compare it with their own.
#[no_mangle]
pub extern "C" fn hb_pose_frame_size() -> usize {
    std::mem::size_of::<hb_pose_frame>()
}

/// sizeof(hb_bridge_status) as compiled into the library.
#[no_mangle]
pub extern "C" fn hb_bridge_status_size() -> usize {
    std::mem::size_of::<hb_bridge_status>()
}

/// sizeof(hb_subscriber_stats) as compiled into the library.
#[no_mangle]
pub extern "C" fn hb_subscriber_stats_size() -> usize {
    std::mem::size_of::<hb_subscriber_stats>()
}

/// The name of a result code, e.g. "HB_ERR_TIMEOUT" (static string; "HB_UNKNOWN" otherwise).
#[no_mangle]
pub extern "C" fn hb_result_name(code: i32) -> *const c_char {
    use hb_result::*;
    let name: &'static str = match code {
        c if c == HB_OK as i32 => "HB_OK\0",
        c if c == HB_NO_NEW_FRAME as i32 => "HB_NO_NEW_FRAME\0",
        c if c == HB_NO_FRAME as i32 => "HB_NO_FRAME\0",
        c if c == HB_ERR_NULL_ARGUMENT as i32 => "HB_ERR_NULL_ARGUMENT\0",
        c if c == HB_ERR_INVALID_ARGUMENT as i32 => "HB_ERR_INVALID_ARGUMENT\0",
        c if c == HB_ERR_ZENOH as i32 => "HB_ERR_ZENOH\0",
        c if c == HB_ERR_TIMEOUT as i32 => "HB_ERR_TIMEOUT\0",
        c if c == HB_ERR_INCOMPATIBLE as i32 => "HB_ERR_INCOMPATIBLE\0",
        c if c == HB_ERR_CLOSED as i32 => "HB_ERR_CLOSED\0",
        c if c == HB_ERR_DECODE as i32 => "HB_ERR_DECODE\0",
        c if c == HB_ERR_INTERNAL as i32 => "HB_ERR_INTERNAL\0",
        _ => "HB_UNKNOWN\0",
    };
    name.as_ptr().cast()
}

/// The message of the last failure on the calling thread ("" if none). Valid until the next
/// failing call on this thread; copy it to keep it.
#[no_mangle]
pub extern "C" fn hb_last_error_message() -> *const c_char {
    LAST_ERROR.with(|slot| slot.borrow().as_ptr())
}

/// Opens a session from a Zenoh JSON5 configuration string. On success *out is a new handle
/// (close it with hb_session_close); on failure *out is NULL.
///
/// # Safety
/// `json5` is NULL or NUL-terminated; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn hb_session_open_config(
    json5: *const c_char,
    out: *mut *mut hb_session,
) -> hb_result {
    guarded(|| {
        let slot = out_ptr(out)?;
        let client = Client::open_config(text(json5, "json5")?)?;
        *slot = Box::into_raw(Box::new(hb_session(client)));
        Ok(hb_result::HB_OK)
    })
}

/// Opens a peer session that connects to `endpoint` (e.g. "tcp/127.0.0.1:7447") with scouting
/// off. Succeeds when no bridge is there yet: the state stays HB_STATE_DISCONNECTED while Zenoh
/// retries in the background.
///
/// # Safety
/// `endpoint` is NULL or NUL-terminated; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn hb_session_open_endpoint(
    endpoint: *const c_char,
    out: *mut *mut hb_session,
) -> hb_result {
    guarded(|| {
        let slot = out_ptr(out)?;
        let client = Client::open_endpoint(text(endpoint, "endpoint")?)?;
        *slot = Box::into_raw(Box::new(hb_session(client)));
        Ok(hb_result::HB_OK)
    })
}

unsafe fn out_ptr<'a, T>(out: *mut *mut T) -> Result<&'a mut *mut T, Error> {
    let slot = out.as_mut().ok_or_else(|| null("out"))?;
    *slot = std::ptr::null_mut();
    Ok(slot)
}

/// What the session knows about the bridge; HB_STATE_CLOSED for NULL. Never blocks.
///
/// # Safety
/// `session` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn hb_session_state(session: *const hb_session) -> hb_connection_state {
    catch_unwind(AssertUnwindSafe(|| match session.as_ref() {
        Some(s) => s.0.state(),
        None => hb_connection_state::HB_STATE_CLOSED,
    }))
    .unwrap_or(hb_connection_state::HB_STATE_CLOSED)
}

/// Asks every bridge for its status, waiting at most `timeout_ms`; writes up to `capacity`
/// statuses to `out` and their number to *count. HB_ERR_TIMEOUT when none answered,
/// HB_ERR_INCOMPATIBLE when only newer bridges did. Blocks: not for the per-frame path.
///
/// # Safety
/// `session` is NULL or live; `out` is NULL or has room for `capacity`; `count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn hb_session_query_status(
    session: *const hb_session,
    timeout_ms: u32,
    out: *mut hb_bridge_status,
    capacity: usize,
    count: *mut usize,
) -> hb_result {
    guarded(|| {
        let session = handle(session, "session")?;
        let count = writable(count, "count")?;
        *count = 0;
        if out.is_null() || capacity == 0 {
            return Err(Error::new(
                hb_result::HB_ERR_NULL_ARGUMENT,
                "argument out is NULL or capacity is 0",
            ));
        }
        let dst = std::slice::from_raw_parts_mut(out, capacity);
        *count = session
            .0
            .query_status(Duration::from_millis(timeout_ms as u64), dst)?;
        Ok(hb_result::HB_OK)
    })
}

/// Closes the session and frees the handle (NULL is ignored). Subscribers stay valid, keep
/// their last frame and report HB_STATE_CLOSED; close them too.
///
/// # Safety
/// `session` is NULL or a live handle, not used again afterwards.
#[no_mangle]
pub unsafe extern "C" fn hb_session_close(session: *mut hb_session) {
    if !session.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(session))));
    }
}

/// Subscribes to the poses of `source_id` (one key chunk; "*" for every source). Frames go to
/// the latest slot (hb_subscriber_poll_latest) and, if queue_capacity > 0, to a FIFO of that
/// many frames (hb_subscriber_poll_next; the oldest is dropped when full).
///
/// # Safety
/// `session` is NULL or live; `source_id` NULL or NUL-terminated; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn hb_subscribe(
    session: *const hb_session,
    source_id: *const c_char,
    queue_capacity: u32,
    out: *mut *mut hb_subscriber,
) -> hb_result {
    guarded(|| {
        let slot = out_ptr(out)?;
        let session = handle(session, "session")?;
        let sub = session
            .0
            .subscribe(text(source_id, "source_id")?, queue_capacity as usize)?;
        *slot = Box::into_raw(Box::new(hb_subscriber(sub)));
        Ok(hb_result::HB_OK)
    })
}

/// Copies the latest frame into *out: HB_OK when new since the previous call, HB_NO_NEW_FRAME
/// when the same frame again, HB_NO_FRAME (out untouched) before the first. Non-blocking and
/// allocation-free: call it every game frame.
///
/// # Safety
/// `sub` is NULL or live; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn hb_subscriber_poll_latest(
    sub: *const hb_subscriber,
    out: *mut hb_pose_frame,
) -> hb_result {
    guarded(|| {
        Ok(handle(sub, "subscriber")?
            .0
            .poll_latest(writable(out, "out")?))
    })
}

/// Moves the oldest queued frame into *out (HB_OK) or returns HB_NO_FRAME when none is queued.
///
/// # Safety
/// `sub` is NULL or live; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn hb_subscriber_poll_next(
    sub: *const hb_subscriber,
    out: *mut hb_pose_frame,
) -> hb_result {
    guarded(|| {
        Ok(handle(sub, "subscriber")?
            .0
            .poll_next(writable(out, "out")?))
    })
}

/// Copies the subscriber's counters into *out.
///
/// # Safety
/// `sub` is NULL or live; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn hb_subscriber_get_stats(
    sub: *const hb_subscriber,
    out: *mut hb_subscriber_stats,
) -> hb_result {
    guarded(|| {
        *writable(out, "out")? = handle(sub, "subscriber")?.0.stats();
        Ok(hb_result::HB_OK)
    })
}

/// The state of the subscriber's session (HB_STATE_CLOSED for NULL or a closed session).
///
/// # Safety
/// `sub` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn hb_subscriber_state(sub: *const hb_subscriber) -> hb_connection_state {
    catch_unwind(AssertUnwindSafe(|| match sub.as_ref() {
        Some(s) => s.0.state(),
        None => hb_connection_state::HB_STATE_CLOSED,
    }))
    .unwrap_or(hb_connection_state::HB_STATE_CLOSED)
}

/// Ends the subscription and frees the handle (NULL is ignored).
///
/// # Safety
/// `sub` is NULL or a live handle, not used again afterwards.
#[no_mangle]
pub unsafe extern "C" fn hb_subscriber_close(sub: *mut hb_subscriber) {
    if !sub.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(sub))));
    }
}
