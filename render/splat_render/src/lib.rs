//! Rasterising Gaussian splats (and opaque meshes) into camera images, headless, on any wgpu adapter.
//!
//! Conventions (pinned by tests): cameras are COLMAP's camera-from-world rigid transforms with OpenCV axes
//! (x right, y down, z forward) and pinhole intrinsics in pixels; pixel `(i, j)` has its centre at
//! `(i + 0.5, j + 0.5)`; the world is the scene frame (metric ENU for georeferenced sites). The GPU passes take
//! [`Camera::view_matrix`] (camera-from-world, *not* an OpenGL look-down-−z view matrix); the mesh pass maps camera
//! points to wgpu clip space with [`Camera::clip_from_camera`] (reversed-Z, infinite far plane).
//!
//! * [`GpuContext`]: the adapter, picked from `WGPU_BACKEND` / `WGPU_ADAPTER_NAME` (lavapipe works).
//! * [`SplatRenderer`]: the tile-based compute rasteriser, for batches of cameras ([`forward`]).
//! * [`CpuRenderer`]: the native CPU rasteriser with the same frames ([`cpu`]), for machines without a GPU.
//! * [`SceneRenderer`]: a scene on the path `renderer = auto | gpu | cpu` resolves to ([`select`]).
//! * [`mesh`]: triangle meshes depth-tested against the splats.
//! * [`reference`]: the plain-Rust rasteriser that every GPU kernel is tested against (slow and clear), and
//!   [`reference_backward`], its f64 forward and backward; both use one projection and the constants of [`types`].
//! * [`cameras`]: camera files (`CAMERAS.json`, COLMAP models, trajectories).
//! * [`loss`]: the photometric training loss (L1 + D-SSIM) and its gradient image on the GPU, feeding
//!   [`SplatBackward`]; [`reference_loss`] is its CPU version (and the evaluation scores).
//! * [`optim`]: the GPU-resident training step (Adam, regularisers, densification statistics, MCMC noise) on a
//!   [`GpuScene`] in place; [`reference_optim`] holds its formulas on the CPU.

pub mod backward;
pub mod bench;
pub mod camera;
pub mod cameras;

pub mod context;
pub mod cpu;
pub mod error;
pub mod forward;
pub mod gpu_types;
mod gpu_util;
pub mod image_io;
pub mod loss;

pub mod mesh;
pub mod optim;
pub mod reference;
pub mod reference_backward;
pub mod reference_loss;
pub mod reference_optim;
mod reference_project;
pub mod select;
pub mod types;

pub use backward::SplatBackward;
pub use camera::{Camera, Intrinsics};
pub use context::GpuContext;
pub use cpu::CpuRenderer;
pub use error::RenderError;
pub use forward::{GpuScene, RenderOutput, SplatRenderer};
pub use loss::{ImageGradient, LossValue, PhotometricLoss};
pub use mesh::{MeshScene, TriangleMesh};
pub use reference::render_reference;
pub use select::{RenderPath, RendererKind, SceneRenderer};
pub use types::{Frame, RenderSettings};
