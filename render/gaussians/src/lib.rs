//! Gaussian splats in the scene frame (metric ENU when the site is georeferenced), as a struct of arrays, and the
//! standard 3DGS PLY interchange format (`shared/design/splatting.md` §1): INRIA attribute names looked up by name,
//! so INRIA, Brush and SuperSplat-style files (with or without normals, any property order) load.
//!
//! Stored values are the *raw* (pre-activation) parameters, as in the files: `opacity` is a logit, `scale` is log,
//! `rotation` is an unnormalised quaternion (w first in the file), SH coefficients are raw. [`Gaussians::opacity`],
//! [`Gaussians::scale`] and [`sh::eval_colour`] apply the activations.
//!
//! Owns the data model and its file format; knows nothing of GPUs.

mod error;
pub mod init;
mod ply;
pub mod sh;
mod splats;

pub use error::PlyError;
pub use ply::{PlyScalar, read_ply, read_ply_bytes, write_ply, write_ply_bytes};
pub use splats::Gaussians;
