//! Shading: the Blinn-Phong model (`model.rs`, each formula once, generic over `Real`), applied
//! to one hit at a time (`point.rs`) or eight (`batch.rs`), by kernels whose effects are
//! compile-time constants (`kernel.rs`).

pub(crate) mod batch;
pub mod kernel;
pub mod model;
pub(crate) mod point;
pub mod varying;
