//! `SITE_DIR/site.toml`: what a site is made of and in which frame, written by `swarmtwin mesh` and read by every
//! stage that flies in or renders the site. Paths are relative to the site folder.
//!
//! ```toml
//! format = 1
//! units = "m"                       # "m" for ENU sites, "arbitrary" without GPS
//! [frame]                           # as in reconstruct.json
//! type = "enu"
//! origin_lat = 46.84
//! origin_lon = -91.99
//! origin_alt = 190.0
//! [files]
//! sparse_model = "sparse/0"        # none for an imported site (`swarmtwin import-site`)
//! splats = "splats_clean.ply"     # the trained splats less the floaters (`swarmtwin mesh`)
//! splats_from_sha256 = "9f2c..."  # of the trainer's splats.ply they were made from
//! collision_mesh = "collision.ply"
//! collision_glb = "collision.glb"
//! heightfield = "heightfield.bin"
//! orthophoto = "mesh/orthophoto.png"   # a nadir render of the splats covering `bounds` in x and y
//! [bounds]                          # of the collision mesh, scene frame
//! min = [-60.0, -40.0, -3.0]
//! max = [60.0, 40.0, 18.0]
//! [ground]                          # top-surface heights of the heightfield
//! z_min = -2.5
//! z_max = 17.0
//! cell = 0.5
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sparse_model::SiteFrame;

pub const MANIFEST_FILE: &str = "site.toml";
pub const FORMAT: u32 = 1;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteManifest {
    pub format: u32,
    /// "m" (metric ENU) or "arbitrary" (no GPS: the scale is arbitrary).
    pub units: String,
    pub frame: SiteFrame,
    pub files: SiteFiles,
    pub bounds: Bounds,
    pub ground: GroundRange,
    /// Where an imported site comes from (`swarmtwin import-site`); none for a site built from photos.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<SiteSource>,
}

/// The survey product an imported site was built from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteSource {
    /// `pointcloud`, `dem`, `mesh` or `tiles`.
    pub kind: String,
    /// The file it was read from.
    pub path: PathBuf,
    /// Its coordinate reference system (e.g. `EPSG:32615`), from which the ENU frame was reached.
    pub crs: String,
    /// How its heights were read (the vertical datum, or that none was given).
    pub vertical: String,
    /// The site embedded in this surround (`import-site --around`), whose frame, splats and mesh it keeps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub around: Option<PathBuf>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteFiles {
    /// The COLMAP model of a photo site (its cameras); none for an imported site.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sparse_model: Option<PathBuf>,
    pub splats: PathBuf,
    /// The SHA-256 (hex) of the trainer's `splats.ply` that `splats` was made from, when they differ (`mesh`
    /// leaves the floaters out): a site trained again since renders its new splats.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub splats_from_sha256: Option<String>,
    pub collision_mesh: PathBuf,
    pub collision_glb: Option<PathBuf>,
    pub heightfield: PathBuf,
    /// Near-orthographic nadir render of the splats covering `bounds` (x east to the right, north up).
    pub orthophoto: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

impl Bounds {
    pub fn overlaps_xy(&self, o: &Bounds) -> bool {
        (0..2).all(|k| self.min[k] <= o.max[k] && o.min[k] <= self.max[k])
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundRange {
    pub z_min: f32,
    pub z_max: f32,
    /// Heightfield cell edge, scene units.
    pub cell: f64,
}

impl SiteManifest {
    pub fn units_for(frame: &SiteFrame) -> &'static str {
        if frame.is_metric() { "m" } else { "arbitrary" }
    }

    pub fn path(dir: &Path) -> PathBuf {
        dir.join(MANIFEST_FILE)
    }

    /// Write `DIR/site.toml` atomically, with a header comment.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let body = toml::to_string_pretty(self).map_err(std::io::Error::other)?;
        let by = if self.source.is_some() {
            "swarmtwin import-site"
        } else {
            "swarmtwin mesh"
        };
        let text = format!(
            "# swarmtwin site manifest, written by `{by}`; paths are relative to this folder.\n\
             # Frame: {}.\n{body}",
            match self.frame {
                SiteFrame::Enu { .. } =>
                    "metric ENU (x east, y north, z up, metres) about the geodetic origin",
                SiteFrame::Arbitrary => "z up, arbitrary scale (the photos had no GPS)",
            }
        );
        let path = Self::path(dir);
        let tmp = path.with_extension("toml.tmp");
        std::fs::write(&tmp, text)?;
        std::fs::rename(tmp, path)
    }
}
