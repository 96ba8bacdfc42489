//! Stage 2: Gaussian-splatting training. Sparse model + photos -> splats in the site's frame.
//!
//! The renderer's GPU forward and backward passes and the GPU loss (L1 + λ D-SSIM, [`splat_render::loss`]) do the
//! per-pixel work; Adam and densification run on the CPU over the splat arrays, which are small next to the
//! images for the scenes this tool trains (tens of thousands to a few hundred thousand splats).
//!
//! * [`config`]: every hyper-parameter with its default;
//! * [`data`]: views from a site, undistorted and downscaled, with the every-8th hold-out;
//! * [`loss`]: the CPU photometric loss with its gradient, PSNR and SSIM (evaluation; training with appearance);
//! * [`model`]: parameters and per-group Adam state;
//! * [`strategy`]: the densification strategies (default and MCMC);
//! * [`trainer`]: the loop; [`checkpoint`]: resumable state;
//! * [`site`]: training a site folder end to end; [`synthetic`]: scenes with known poses for tests and benches.

pub mod appearance;
pub mod bench;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod depth_init;
pub mod error;
pub mod model;
pub mod robust;
pub mod site;
pub mod strategy;
pub mod synthetic;
pub mod trainer;

pub use splat_render::reference_loss as loss;

pub use config::{LossDevice, Preset, StrategyKind, TrainConfig};
pub use error::TrainError;
pub use trainer::{Device, StepReport, TrainResult, train};
