use std::path::PathBuf;

/// What can go wrong training, exporting or evaluating a detector; each names the file or field and the fix.
#[derive(Debug, thiserror::Error)]
pub enum DetError {
    /// A config field outside its allowed range (the range as the config reference states it).
    #[error(transparent)]
    Range(#[from] ranges::OutOfRange),
    #[error("dataset {path}: {message}")]
    Dataset { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("detector training config `{field}`: {message}")]
    Config {
        field: &'static str,
        message: String,
    },
    #[error("training diverged at step {step} (a non-finite loss): {hint}")]
    Diverged { step: usize, hint: &'static str },
    #[error("tensor computation failed: {0}")]
    Candle(#[from] candle_core::Error),
    #[error(transparent)]
    Detector(#[from] perception::DetectorError),
}
