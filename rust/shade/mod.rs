//! Shading: the Blinn-Phong model at hit points.

pub(crate) mod batch;
