//! Everything the GPU renderer can report; each variant says how to fix it.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(
        "no GPU adapter found ({detail}); install a Vulkan driver (on Debian/Ubuntu `apt-get install \
         mesa-vulkan-drivers libvulkan1` gives the CPU adapter lavapipe), or choose one with WGPU_BACKEND=vulkan|gl \
         and WGPU_ADAPTER_NAME=<part of its name>"
    )]
    NoAdapter { detail: String },
    #[error("the adapter {adapter} refused to create a device: {detail}")]
    Device { adapter: String, detail: String },
    #[error(
        "the adapter {adapter} cannot {what}, which the renderer needs; install a Vulkan driver (on Debian/Ubuntu \
         `apt-get install mesa-vulkan-drivers libvulkan1`, or `make apt`), or choose another adapter with \
         WGPU_BACKEND=vulkan and WGPU_ADAPTER_NAME=<part of its name>, or render on the CPU (`--renderer cpu`)"
    )]
    Unsupported { adapter: String, what: String },
    #[error(
        "{count} splats need {bytes} bytes in one storage binding, over this adapter's {limit}-byte limit; \
         render fewer splats (prune the scene) or use a GPU adapter with larger storage bindings"
    )]
    TooManySplats {
        count: usize,
        bytes: u64,
        limit: u64,
    },
    #[error(
        "camera {index} is {width}x{height}: sizes must be between 1 and {max} pixels per side; fix the camera's \
         width/height"
    )]
    BadCameraSize {
        index: usize,
        width: u32,
        height: u32,
        max: u32,
    },
    #[error(
        "one camera needs {count} splat-tile intersections, over the {limit} one storage binding holds on this \
         adapter; render at a lower resolution, with fewer or smaller splats, or on a GPU with larger bindings"
    )]
    TooManyIntersections { count: u64, limit: u64 },
    #[error(
        "camera {index} has a non-finite or non-positive intrinsic or pose value ({field}); fix the camera file"
    )]
    BadCamera { index: usize, field: &'static str },
    #[error("the scene has no splats; nothing to render")]
    EmptyScene,
    #[error("GPU work failed: {0}")]
    Gpu(String),
    #[error("the backward's inputs do not match the render it differentiates: {0}")]
    Mismatch(String),
    #[error("camera file {path}: {detail}")]
    CameraFile { path: PathBuf, detail: String },
}
