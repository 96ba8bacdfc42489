use std::path::PathBuf;

/// Errors reading or writing a sparse model. Each names the file and says what to do.
#[derive(Debug, thiserror::Error)]
pub enum SparseModelError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path} is truncated: {what} needs {needed} bytes at offset {offset}, the file has {len}; \
         the model was not written completely: rerun `swarmtwin reconstruct`"
    )]
    Truncated {
        path: PathBuf,
        what: &'static str,
        offset: usize,
        needed: usize,
        len: usize,
    },
    #[error(
        "{path}:{line}: {message}; the text model is malformed: regenerate it with `swarmtwin reconstruct`"
    )]
    Malformed {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error(
        "{path}: camera {camera_id} has unknown model id {model_id}; supported: SIMPLE_PINHOLE, PINHOLE, \
         SIMPLE_RADIAL, RADIAL, OPENCV, OPENCV_FISHEYE, FULL_OPENCV, FOV, SIMPLE_RADIAL_FISHEYE, RADIAL_FISHEYE, \
         THIN_PRISM_FISHEYE"
    )]
    UnknownCameraModel {
        path: PathBuf,
        camera_id: u32,
        model_id: i64,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    #[error(
        "no sparse model in {dir}: expected cameras, images and points3D as .bin or .txt; run \
         `swarmtwin reconstruct IMAGES -o SITE` first"
    )]
    NotFound { dir: PathBuf },
    #[error(
        "{dir}: image {image_id} ({name}) uses camera {camera_id}, which cameras.{ext} does not define"
    )]
    UnknownCamera {
        dir: PathBuf,
        image_id: u32,
        name: String,
        camera_id: u32,
        ext: &'static str,
    },
    #[error("{path}: {message}; rerun `swarmtwin reconstruct` to regenerate the report")]
    Report { path: PathBuf, message: String },
}

impl SparseModelError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
