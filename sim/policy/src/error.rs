use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// A config field outside its allowed range (the range as the config reference states it).
    #[error(transparent)]
    Range(#[from] ranges::OutOfRange),
    #[error("tensor computation failed: {0}")]
    Candle(#[from] candle_core::Error),
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("invalid PPO config `{field}` = {value}: must be {allowed}")]
    Config {
        field: &'static str,
        value: String,
        allowed: &'static str,
    },
    #[error(
        "{path} was trained for `{trained}` (observation {trained_obs}, action {trained_act}) but is used for \
         `{used}` (observation {used_obs}, action {used_act}); train a policy for it with \
         `swarmtwin train-policy {used} -o DIR`"
    )]
    Mismatch {
        path: PathBuf,
        trained: String,
        trained_obs: usize,
        trained_act: usize,
        used: String,
        used_obs: usize,
        used_act: usize,
    },
    #[error(
        "scenario {scenario} has no confrontation to learn (fission.enabled = {fission_enabled}, \
         disturbance.count = {disturbances}); enable fission and add disturbances"
    )]
    NoConfrontation {
        scenario: String,
        fission_enabled: bool,
        disturbances: usize,
    },
    #[error(transparent)]
    Sim(#[from] swarm::SimError),
    #[error("the figure {path} could not be drawn: {message}")]
    Plot { path: PathBuf, message: String },
}

impl PolicyError {
    pub fn file(path: &std::path::Path, message: impl std::fmt::Display) -> Self {
        Self::File {
            path: path.to_path_buf(),
            message: message.to_string(),
        }
    }
}
