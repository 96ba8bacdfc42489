//! Errors of the training stage; each says what to fix.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A config field outside its allowed range (the range as the config reference states it).
    #[error(transparent)]
    Range(#[from] ranges::OutOfRange),
    #[error(
        "training interrupted after step {step}; the last checkpoint is {checkpoint} (resume with --resume)"
    )]
    Interrupted { step: u32, checkpoint: String },
    #[error("config field `{field}`: {why}")]
    Config { field: &'static str, why: String },
    #[error(
        "{path}: no sparse model ({detail}); run `swarmtwin reconstruct IMAGES -o SITE` first, or point at a folder \
         holding sparse/0"
    )]
    NoModel { path: PathBuf, detail: String },
    #[error(
        "the sparse model in {path} has no 3-D points to initialise splats from; reconstruct with more overlap"
    )]
    NoPoints { path: PathBuf },
    #[error("image {path}: {detail}")]
    Image { path: PathBuf, detail: String },
    #[error(
        "camera {camera_id} uses the {model} model, which the trainer cannot undistort; reconstruct with \
         --camera-model SIMPLE_RADIAL, RADIAL, OPENCV or PINHOLE"
    )]
    UnsupportedCamera { camera_id: u32, model: String },
    #[error("only {count} registered image(s) with photos: training needs at least 2")]
    TooFewImages { count: usize },
    #[error(
        "a non-finite value appeared at step {step} ({what}); the last good checkpoint {checkpoint} is kept: lower \
         the learning rates or resume from it"
    )]
    NotFinite {
        step: u32,
        what: String,
        checkpoint: String,
    },
    #[error("checkpoint {path}: {detail}")]
    Checkpoint { path: PathBuf, detail: String },
    #[error(transparent)]
    Render(#[from] splat_render::RenderError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Ply(#[from] gaussians::PlyError),
}

impl TrainError {
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
