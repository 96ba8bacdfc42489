//! Errors of loading a site mesh (shared by the PLY and OBJ readers and the mesh type).

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum SiteMeshError {
    #[error("cannot read site mesh {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path}:{line}: {message}; the mesh must be a Wavefront OBJ with `v x y z` and `f a b c ...` lines"
    )]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error(
        "{path}: the mesh has no triangles; regenerate it (`swarmtwin mesh SITE_DIR`) or drop --site"
    )]
    Empty { path: PathBuf },
    #[error("{path}: invalid triangle mesh ({message}); rebuild it with `swarmtwin mesh SITE_DIR`")]
    Invalid { path: PathBuf, message: String },
    #[error("{path}: unknown mesh format; give a .ply or .obj file")]
    Format { path: PathBuf },
}

impl SiteMeshError {
    /// The same error, naming `path`.
    pub(crate) fn at(self, path: &Path) -> Self {
        let path = path.to_path_buf();
        match self {
            Self::Empty { .. } => Self::Empty { path },
            Self::Invalid { message, .. } => Self::Invalid { path, message },
            other => other,
        }
    }
}
