//! Acceleration structures and ray queries: `Geometry`, the immutable traced scene, and the
//! trees it owns.
//!
//! Data flow: `scene/` descriptions -> `Geometry::build` (render space, one BVH over meshes
//! placed once, a tree over instances for shared meshes) -> the renderer's rays and hits. The
//! files depend on each other in one direction only, each on those listed before it:
//!
//! - `triangle`: `Hit`, ray constructors, the watertight test and the tie-break;
//! - `packet`: the binary tree and the traversal of packets of rays (8x8 camera tiles, a tile's
//!   shadow or mirror rays, a single ray as a packet of one);
//! - `build`: one PLOC build into the packet tree (and the CWBVH when asked), large meshes in
//!   parallel parts;
//! - `bvh`: `Bvh`, the triangles in leaf order, and the CWBVH built on demand with its
//!   single-ray traversal;
//! - `tlas`: the SAH tree over instance boxes, in the CWBVH and the packet layout;
//! - `instanced`: meshes placed by several instances, stored once under a tree of instances;
//! - `geometry`: `Geometry`, which places the instances and builds the trees.

pub mod build;
pub mod bvh;
pub mod geometry;
pub mod instanced;
pub mod packet;
pub(crate) mod tlas;
pub mod triangle;
