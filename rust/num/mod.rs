//! The number types the model runs on: `Real` (f32, f64 and eight f32 lanes) with its vector
//! `V3`, the lane types (AVX2 or portable), and the choice between their two compiled copies.

pub(crate) mod lanes;
pub mod real;
pub mod simd;
