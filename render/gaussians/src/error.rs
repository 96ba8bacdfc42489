use std::path::PathBuf;

/// A PLY that cannot be loaded as Gaussian splats. Each variant names the file and the fix.
#[derive(Debug, thiserror::Error)]
pub enum PlyError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path} is not a PLY file (it must start with `ply` and end its header with `end_header`)"
    )]
    NotPly { path: PathBuf },
    #[error(
        "{path}: unsupported PLY format {format:?}; write `binary_little_endian 1.0` or `ascii 1.0`"
    )]
    Format { path: PathBuf, format: String },
    #[error("{path}: malformed header line {line:?}")]
    Header { path: PathBuf, line: String },
    #[error("{path}: no `vertex` element; a splat PLY stores one vertex per Gaussian")]
    NoVertices { path: PathBuf },
    #[error(
        "{path}: vertex property `{name}` is missing (splat PLYs need x y z, scale_0..2, rot_0..3, opacity, f_dc_0..2)"
    )]
    MissingProperty { path: PathBuf, name: String },
    #[error(
        "{path}: {count} f_rest_* properties match no SH degree (0, 9, 24 or 45 for degrees 0 to 3); \
         the file is damaged or not a 3DGS export"
    )]
    ShCount { path: PathBuf, count: usize },
    #[error(
        "{path}: truncated: {vertices} vertices need {needed} bytes of data, the file has {available}"
    )]
    Truncated {
        path: PathBuf,
        vertices: usize,
        needed: usize,
        available: usize,
    },
    #[error(
        "{path}: splat {index} has a non-finite `{property}` ({value}); remove or repair that splat"
    )]
    NonFinite {
        path: PathBuf,
        index: usize,
        property: String,
        value: f64,
    },
    #[error(
        "{path}: element `{element}` before `vertex` has list properties, which this reader cannot skip"
    )]
    Unskippable { path: PathBuf, element: String },
    #[error("{path}: ascii data line {line}: {message}")]
    Ascii {
        path: PathBuf,
        line: usize,
        message: String,
    },
}
