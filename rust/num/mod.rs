//! The number types the model runs on: eight f32 lanes (AVX2 or portable) and the choice
//! between their two compiled copies.

pub(crate) mod lanes;
pub mod simd;
