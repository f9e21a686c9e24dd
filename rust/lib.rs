//! phongtrace: Blinn-Phong ray tracing of triangle meshes.
//!
//! ```text
//!  scene/   Mesh, Instance, Camera, Light, Material: validated descriptions in world space;
//!           place.rs puts camera and lights into the render space of a built Geometry
//!             │
//!  accel/   Geometry: triangles in render space and their BVHs, built once, shared read-only
//!             │
//!  render/  Plan (effects, outputs, samples) -> bands of 8x8 tiles in parallel:
//!           camera rays -> trace (accel/) -> shade (shade/) -> film
//!             │
//!  shade/   the model (model.rs, once, generic over num::Real), one hit or eight lanes
//!  num/     Real (f32, f64, 8 lanes), the lane types, the AVX2/portable dispatch
//!  precise/ precision="f64": its own f64 geometry and BVH, shaded by the same model
//!  python/  NumPy arrays and Python exceptions (feature "python")
//! ```
//! Everything that validates, allocates or builds happens before `render::render`; the loop
//! only traces and shades. `python/` (feature `python`) is the only folder that knows PyO3.

pub mod accel;
pub mod error;
pub mod num;
pub mod precise;
pub mod render;
pub mod scene;
pub mod shade;

#[cfg(feature = "python")]
mod python;

pub use accel::bvh::{BuildQuality, Bvh};
pub use accel::geometry::Geometry;
pub use accel::triangle::Hit;
pub use error::{Error, Result};
pub use num::simd::Simd;
pub use render::film::Frame;
pub use render::plan::{Effects, Options, Outputs, Plan, SceneLight};
pub use render::{render, render_with, with_threads, Fixed, General, Kernel, Progress, Stats};
pub use scene::camera::Camera;
pub use scene::instance::{check_transform, Instance};
pub use scene::light::Light;
pub use scene::material::{Material, SpecularModel};
pub use scene::mesh::Mesh;
