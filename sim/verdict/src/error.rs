use thiserror::Error;

#[derive(Debug, Error)]
pub enum VerdictError {
    #[error(
        "check `{check}`: `{metric}` is not a metric of this run; the metrics are: {known}. Fix the name in [expect]"
    )]
    UnknownMetric {
        check: String,
        metric: String,
        known: String,
    },
    #[error(
        "check `{check}`: cannot read {expr:?}: {why}. Write an operator and a number or a metric, e.g. \"<= 120\", \">= protected_radius_m\", or a table {{ check = \">= 0.9\", rate = 0.95 }}"
    )]
    Malformed {
        check: String,
        expr: String,
        why: String,
    },
    #[error("reading the expect file {path}: {message}")]
    File {
        path: std::path::PathBuf,
        message: String,
    },
}
