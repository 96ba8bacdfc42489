//! Rasterising Gaussian splats into camera images.
//!
//! Conventions (pinned by tests): cameras are COLMAP's camera-from-world rigid transforms with OpenCV axes
//! (x right, y down, z forward) and pinhole intrinsics in pixels; pixel `(i, j)` has its centre at
//! `(i + 0.5, j + 0.5)`; the world is the scene frame. [`reference`] is the plain-Rust rasteriser that every GPU
//! kernel is tested against (slow and clear, f32, the constants of `shared/design/splatting.md` §3).

pub mod camera;
pub mod reference;

pub use camera::Camera;
pub use reference::{Frame, RenderSettings, render_reference};
