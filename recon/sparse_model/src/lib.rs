//! COLMAP sparse models (cameras, images with camera-from-world poses, 3-D points with tracks), read from and
//! written to COLMAP's binary (`.bin`) and text (`.txt`) formats, into glam types; plus the site frame recorded by
//! the reconstruction stage (`reconstruct.json`).
//!
//! Frames: every pose here is COLMAP's **camera-from-world** rigid transform ([`CamFromWorld`]): a world point `X`
//! maps to camera coordinates `R X + t`, with OpenCV camera axes (x right, y down, z forward). The world is the
//! site frame: metric ENU (x east, y north, z up, metres) when [`SiteFrame::Enu`], otherwise arbitrary.
//! Image pixels follow COLMAP: the centre of the top-left pixel is at `(0.5, 0.5)`.
//!
//! This crate owns parsing and formats only; it knows nothing of rendering or simulation.

mod binary;
mod camera;
mod error;
mod image;
mod model;
mod point;
mod site;
mod text;

pub use binary::{read_cameras_bin, read_images_bin, read_points3d_bin};
pub use camera::{Camera, CameraModel, Pinhole};
pub use error::SparseModelError;
pub use image::{CamFromWorld, Image, Point2D};
pub use model::{ModelFormat, SparseModel};
pub use point::{Point3D, TrackElement};
pub use site::{Reconstruction, SiteFrame};
