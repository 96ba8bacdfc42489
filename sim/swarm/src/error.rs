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

/// The allowed ranges a validation states as it checks: (field, range) per check.
#[derive(Default, Debug)]
pub(crate) struct Ranges(pub Vec<(String, String)>);

impl Ranges {
    /// [`check`], noting `field`'s `allowed` range (a list's `[i]` dropped: one range for the list).
    pub(crate) fn check(
        &mut self,
        field: &str,
        value: f64,
        ok: bool,
        allowed: &str,
    ) -> Result<(), SimError> {
        let name = field.split('[').next().unwrap_or(field);
        if !self.0.iter().any(|(f, a)| f == name && a == allowed) {
            self.0.push((name.to_string(), allowed.to_string()));
        }
        check(field, value, ok, allowed)
    }
}

pub(crate) fn check(field: &str, value: f64, ok: bool, allowed: &str) -> Result<(), SimError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(SimError::OutOfRange {
            field: field.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        })
    }
}
