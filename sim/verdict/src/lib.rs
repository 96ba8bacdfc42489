//! Validation that can fail: acceptance checks (`[expect]` in a scenario file or an expect file) over the metrics
//! of runs, evaluated over every run and seed into a verdict, Monte-Carlo spreads of the metrics, and the verdict
//! as JUnit XML.
//!
//! Data flows one way: [`check`] parses the checks, [`verdict`] evaluates them over run metrics (JSON objects as
//! `metrics.json` holds them) and aggregates the seeds, [`junit`] writes a verdict for CI systems.

pub mod check;
mod error;
pub mod junit;
pub mod verdict;

pub use check::{Check, Checks, Op, Rhs};
pub use error::VerdictError;
pub use verdict::{CheckResult, RunGroup, SeedOutcome, Verdict, metric_spreads};
