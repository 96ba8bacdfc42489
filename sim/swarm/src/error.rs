use std::path::PathBuf;

/// Errors of the simulator. Each names the field or file and says what is allowed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("config field `{field}` = {value} is out of range: {allowed}")]
    OutOfRange {
        field: String,
        value: String,
        allowed: String,
    },
    #[error("scenario file {path}: {message}")]
    ScenarioFile { path: PathBuf, message: String },
    #[error(
        "unknown scenario {name:?}: built-in scenarios are {known}; or pass a .toml scenario file"
    )]
    UnknownScenario { name: String, known: String },
    #[error("config overrides: {message}")]
    Overrides { message: String },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("plotting {path}: {message}")]
    Plot { path: PathBuf, message: String },
    #[error(transparent)]
    Site(#[from] site::SiteMeshError),
}

/// A validation's range-stating checks ([`ranges::Ranges`]) over f64 values, which must also be finite.
#[derive(Default, Debug)]
pub(crate) struct Ranges(pub ranges::Ranges);

impl Ranges {
    pub(crate) fn check(
        &mut self,
        field: &str,
        value: f64,
        ok: bool,
        allowed: &str,
    ) -> Result<(), SimError> {
        Ok(self
            .0
            .check(field, value, ok && value.is_finite(), allowed)?)
    }
}

impl From<ranges::OutOfRange> for SimError {
    fn from(e: ranges::OutOfRange) -> Self {
        SimError::OutOfRange {
            field: e.field,
            value: e.value,
            allowed: e.allowed,
        }
    }
}
