//! Descriptions of what to render, validated once: meshes (and OBJ files), instances, the
//! camera, lights and materials, and their placement in a built geometry's render space.

pub mod camera;
pub mod instance;
pub mod light;
pub mod material;
pub mod mesh;
pub mod obj;
pub mod place;
pub mod texture;
