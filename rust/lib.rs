//! phongtrace: Blinn-Phong ray tracing of triangle meshes.
//!
//! ```text
//!  Mesh (object space) ──┐                                   ┌─> Frame (color, depth, normal, ids)
//!  transform per instance├─> scene::Geometry ──┐             │
//!                        │   (world tris, BVH) ├─> render ───┘   rows in parallel, 8x8 tiles:
//!  Camera ───────────────┘                     │                 generate -> trace -> shade
//!  Lights, Materials, options ─> effects::Plan ┘
//! ```
//! Everything that validates, allocates or builds happens before `render::render`; the loop
//! only traces and shades. `python.rs` (feature `python`) is the only file that knows PyO3.

pub mod bvh;
pub mod bvh_build;
pub mod camera;
pub mod effects;
pub mod error;
pub mod image;
pub mod instance;
mod lanes;
pub mod light;
pub mod material;
pub mod mesh;
pub mod obj;
pub mod packet;
pub mod precise;
pub mod render;
pub mod sample;
pub mod scene;
mod shade;

#[cfg(feature = "python")]
mod python;

pub use bvh::{BuildQuality, Bvh, Hit};
pub use camera::Camera;
pub use effects::{Effects, Options, Outputs, Plan, SceneLight};
pub use error::{Error, Result};
pub use image::Frame;
pub use light::Light;
pub use material::{Material, SpecularModel};
pub use mesh::Mesh;
pub use packet::Simd;
pub use render::{render, render_with, with_threads, Fixed, General, Kernel, Progress, Stats};
pub use scene::{check_transform, Geometry, Instance};
