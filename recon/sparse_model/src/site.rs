//! A reconstruction (a site folder written by the reconstruction stage): the model in `sparse/0` and its frame in `reconstruct.json`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::SparseModelError;
use crate::model::SparseModel;

/// The world frame of a site.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum SiteFrame {
    /// Metric, gravity-aligned ENU (x east, y north, z up, metres) about a geodetic origin (WGS84 degrees, metres).
    Enu {
        origin_lat: f64,
        origin_lon: f64,
        origin_alt: f64,
    },
    /// Up is +z as estimated from the cameras/ground; the scale is arbitrary (no GPS).
    Arbitrary,
}

impl SiteFrame {
    pub fn is_metric(&self) -> bool {
        matches!(self, Self::Enu { .. })
    }
}

#[derive(Debug, Clone)]
pub struct Reconstruction {
    pub dir: PathBuf,
    pub frame: SiteFrame,
    pub model: SparseModel,
    /// The whole `reconstruct.json` report.
    pub report: serde_json::Value,
}

impl Reconstruction {
    /// Open `SITE_DIR` (its `reconstruct.json` marks a finished reconstruction).
    pub fn open(dir: &Path) -> Result<Self, SparseModelError> {
        let report_path = dir.join("reconstruct.json");
        let text = std::fs::read_to_string(&report_path).map_err(|e| SparseModelError::Report {
            path: report_path.clone(),
            message: format!(
                "cannot read it ({e}); is this a site folder written by `swarmtwin reconstruct`?"
            ),
        })?;
        let report: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| SparseModelError::Report {
                path: report_path.clone(),
                message: format!("not valid JSON ({e})"),
            })?;
        let frame = serde_json::from_value(report.get("frame").cloned().unwrap_or_default())
            .map_err(|e| SparseModelError::Report {
                path: report_path.clone(),
                message: format!("field `frame` is missing or malformed ({e})"),
            })?;
        let model = SparseModel::read(&dir.join("sparse/0"))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            frame,
            model,
            report,
        })
    }

    /// Directory of the images the model refers to by name.
    pub fn images_dir(&self) -> PathBuf {
        self.dir.join("images")
    }
}
