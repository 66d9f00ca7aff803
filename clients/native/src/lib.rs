//! handbridge native client: the hand-pose stream of a handbridge bridge over Zenoh, behind a
//! C ABI (include/handbridge.h) for Unity, Unreal and native engines.
//!
//! The wire is the repository's `proto/handtrack/v1/*.proto`, compiled by prost at build time.
//! Units and frames are the wire's: metres, the tracker's right-handed world frame, quaternions
//! (x, y, z, w). The engine wrappers (clients/unity, clients/unreal) convert to their frames.

pub mod client;
pub mod convert;
pub mod ffi;
pub mod types;

/// The prost bindings of package handtrack.v1.
pub mod proto {
    #![allow(clippy::all, missing_docs)]
    include!(concat!(env!("OUT_DIR"), "/handtrack.v1.rs"));
}

pub use client::{Client, Error, PoseSubscriber};
