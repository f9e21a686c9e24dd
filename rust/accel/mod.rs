//! Acceleration structures and ray queries: the watertight triangle test, the CWBVH (single
//! rays), the packet tree (camera tiles), the two-level tree over instances, their builds, and
//! `Geometry`, the immutable traced scene that owns them.

pub mod build;
pub mod bvh;
pub mod geometry;
pub mod instanced;
pub mod packet;
