//! [`Site`]: one whole reconstructed site, loaded from `SITE_DIR/site.toml` and checked: every file it names
//! exists, its frame is the one `reconstruct.json` recorded, and the collision mesh, the manifest's bounds and the
//! heightfield overlap. What `simulate`, `render` and `serve` take with `--site`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use sparse_model::SiteFrame;

use crate::geometry::SiteGeometry;
use crate::heightfield::{Heightfield, HeightfieldError};
use crate::manifest::{Bounds, MANIFEST_FILE, SiteManifest};
use crate::mesh::{SiteMesh, SiteMeshError};

#[derive(Debug, thiserror::Error)]
pub enum SiteError {
    #[error("{dir} is not a folder; run `swarmtwin reconstruct IMAGES -o {dir}` first")]
    NoFolder { dir: PathBuf },
    #[error(
        "{path} is missing: the site has no collision mesh yet; run `swarmtwin mesh {dir}` (after `swarmtwin train {dir}`)"
    )]
    NoManifest { path: PathBuf, dir: PathBuf },
    #[error("{path}: {message}")]
    Manifest { path: PathBuf, message: String },
    #[error("{manifest}: `{field}` names {path}, which does not exist; {fix}")]
    MissingFile {
        manifest: PathBuf,
        field: &'static str,
        path: PathBuf,
        fix: &'static str,
    },
    #[error(
        "{manifest}: its frame {manifest_frame} differs from {report}'s {report_frame}: the site was reconstructed again after the mesh was built; run `swarmtwin mesh {dir}` again"
    )]
    FrameMismatch {
        manifest: PathBuf,
        report: PathBuf,
        manifest_frame: String,
        report_frame: String,
        dir: PathBuf,
    },
    #[error(
        "{what} of {dir} do not overlap ({a:?} vs {b:?}); the files come from different sites: run `swarmtwin mesh {dir}` again"
    )]
    BoundsMismatch {
        dir: PathBuf,
        what: &'static str,
        a: Bounds,
        b: Bounds,
    },
    #[error(transparent)]
    Mesh(#[from] SiteMeshError),
    #[error(transparent)]
    Heightfield(#[from] HeightfieldError),
}

/// The trainer's splats in a site folder (`swarmtwin train` writes them).
pub const TRAINED_SPLATS: &str = "splats.ply";
/// The splats `swarmtwin mesh` writes beside them for rendering: the trained ones less the floaters
/// ([`crate::floaters`]).
pub const SITE_SPLATS: &str = "splats_clean.ply";

/// `DIR/site.toml`, parsed and of this format.
fn read_manifest(dir: &Path) -> Result<(PathBuf, SiteManifest), SiteError> {
    let mpath = dir.join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&mpath).map_err(|_| SiteError::NoManifest {
        path: mpath.clone(),
        dir: dir.to_path_buf(),
    })?;
    let manifest: SiteManifest = toml::from_str(&text).map_err(|e| SiteError::Manifest {
        path: mpath.clone(),
        message: e.to_string(),
    })?;
    if manifest.format != crate::manifest::FORMAT {
        return Err(SiteError::Manifest {
            path: mpath,
            message: format!(
                "format {} is not {}; rebuild it with `swarmtwin mesh {}`",
                manifest.format,
                crate::manifest::FORMAT,
                dir.display()
            ),
        });
    }
    Ok((mpath, manifest))
}

/// The SHA-256 of a file's contents, in hex (`None` when it cannot be read), read once per process while its size
/// and modification time stay the same: `validate --seeds N` keys every run on the same site files, and every run
/// checks its site's splats against the digest in `site.toml`.
pub fn file_sha256(path: &Path) -> Option<String> {
    use sha2::Digest as _;
    type Seen = std::collections::BTreeMap<PathBuf, (u64, std::time::SystemTime, String)>;
    static DIGESTS: std::sync::Mutex<Seen> = std::sync::Mutex::new(Seen::new());
    let m = std::fs::metadata(path).ok()?;
    let stamp = (m.len(), m.modified().ok()?);
    let mut seen = DIGESTS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((len, t, h)) = seen.get(path)
        && (*len, *t) == stamp
    {
        return Some(h.clone());
    }
    let digest = sha2::Sha256::digest(std::fs::read(path).ok()?);
    let h: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    seen.insert(path.to_path_buf(), (stamp.0, stamp.1, h.clone()));
    Some(h)
}

/// The manifest's splats, unless they were made from a `splats.ply` the trainer has since replaced (trained again
/// after `mesh`): then the new ones, with a warning that the floaters are back until `swarmtwin mesh` runs again.
fn rendered_splats(dir: &Path, manifest: &SiteManifest) -> PathBuf {
    let named = dir.join(&manifest.files.splats);
    let trained = dir.join(TRAINED_SPLATS);
    if let Some(from) = &manifest.files.splats_from_sha256
        && named != trained
        && trained.is_file()
        && file_sha256(&trained).as_ref() != Some(from)
    {
        tracing::warn!(
            "{} changed since {} was made from it (the site was trained again after its mesh): rendering the new \
             splats, floaters and all; run `swarmtwin mesh {}` to rebuild the mesh and leave the floaters out",
            trained.display(),
            named.display(),
            dir.display()
        );
        return trained;
    }
    named
}

/// The splats a site folder is rendered from: with a manifest, its `files.splats` (a site from `mesh` names
/// [`SITE_SPLATS`]; an older one, or an imported one, `splats.ply`), unless the trainer wrote `splats.ply` after
/// them; without one, `splats.ply`, else `splats_init.ply` (the initial splats of a site not trained yet). `None`
/// when none of them exists.
pub fn splats_file(dir: &Path) -> Option<PathBuf> {
    if let Ok((_, manifest)) = read_manifest(dir) {
        let p = rendered_splats(dir, &manifest);
        if p.is_file() {
            return Some(p);
        }
    }
    [TRAINED_SPLATS, "splats_init.ply"]
        .into_iter()
        .map(|n| dir.join(n))
        .find(|p| p.is_file())
}

pub struct Site {
    pub dir: PathBuf,
    pub manifest: SiteManifest,
    geometry: Arc<SiteGeometry>,
}

impl Site {
    pub fn open(dir: &Path) -> Result<Self, SiteError> {
        if !dir.is_dir() {
            return Err(SiteError::NoFolder {
                dir: dir.to_path_buf(),
            });
        }
        let (mpath, manifest) = read_manifest(dir)?;
        let f = &manifest.files;
        let check = |field: &'static str, p: &Path, fix: &'static str| {
            let full = dir.join(p);
            if full.exists() {
                Ok(full)
            } else {
                Err(SiteError::MissingFile {
                    manifest: mpath.clone(),
                    field,
                    path: full,
                    fix,
                })
            }
        };
        if let Some(model) = &f.sparse_model {
            check(
                "files.sparse_model",
                model,
                "run `swarmtwin reconstruct` on the site again",
            )?;
        }
        let splats_fix = if f.splats == Path::new(TRAINED_SPLATS) {
            "run `swarmtwin train SITE_DIR`"
        } else {
            "run `swarmtwin mesh SITE_DIR` (it writes them from the trained splats.ply)"
        };
        check("files.splats", &f.splats, splats_fix)?;
        let mesh_path = check(
            "files.collision_mesh",
            &f.collision_mesh,
            "run `swarmtwin mesh SITE_DIR`",
        )?;
        let hf_path = check(
            "files.heightfield",
            &f.heightfield,
            "run `swarmtwin mesh SITE_DIR`",
        )?;
        // The frame must be the reconstruction's.
        let report = dir.join("reconstruct.json");
        if let Ok(text) = std::fs::read_to_string(&report) {
            let frame: Option<SiteFrame> = serde_json::from_str::<serde_json::Value>(&text)
                .ok()
                .and_then(|v| v.get("frame").cloned())
                .and_then(|v| serde_json::from_value(v).ok());
            if let Some(frame) = frame
                && !same_frame(&frame, &manifest.frame)
            {
                return Err(SiteError::FrameMismatch {
                    manifest: mpath,
                    report,
                    manifest_frame: format!("{:?}", manifest.frame),
                    report_frame: format!("{frame:?}"),
                    dir: dir.to_path_buf(),
                });
            }
        }
        let mesh = SiteMesh::load(&mesh_path)?;
        let heightfield = Heightfield::read(&hf_path)?;
        let (lo, hi) = mesh.bounds();
        let mesh_bounds = Bounds {
            min: lo.to_array(),
            max: hi.to_array(),
        };
        if !mesh_bounds.overlaps_xy(&manifest.bounds) {
            return Err(SiteError::BoundsMismatch {
                dir: dir.to_path_buf(),
                what: "the collision mesh and site.toml's bounds",
                a: mesh_bounds,
                b: manifest.bounds,
            });
        }
        let e = heightfield.extent();
        let hf_bounds = Bounds {
            min: [e[0] as f32, e[1] as f32, 0.0],
            max: [e[2] as f32, e[3] as f32, 0.0],
        };
        if !mesh_bounds.overlaps_xy(&hf_bounds) {
            return Err(SiteError::BoundsMismatch {
                dir: dir.to_path_buf(),
                what: "the collision mesh and the heightfield",
                a: mesh_bounds,
                b: hf_bounds,
            });
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest,
            geometry: Arc::new(SiteGeometry::new(mesh, heightfield)),
        })
    }

    /// Whether `DIR/site.toml` exists (a mesh was built).
    pub fn exists(dir: &Path) -> bool {
        dir.join(MANIFEST_FILE).is_file()
    }

    /// The collision mesh and the heightfield, as obstacles for the simulator.
    pub fn geometry(&self) -> Arc<SiteGeometry> {
        self.geometry.clone()
    }

    /// The splats the site is rendered from ([`splats_file`]).
    pub fn splats_path(&self) -> PathBuf {
        rendered_splats(&self.dir, &self.manifest)
    }

    /// The photo site's COLMAP model; none for an imported site.
    pub fn sparse_model_path(&self) -> Option<PathBuf> {
        self.manifest
            .files
            .sparse_model
            .as_ref()
            .map(|m| self.dir.join(m))
    }

    pub fn collision_mesh_path(&self) -> PathBuf {
        self.dir.join(&self.manifest.files.collision_mesh)
    }

    pub fn is_metric(&self) -> bool {
        self.manifest.frame.is_metric()
    }
}

fn same_frame(a: &SiteFrame, b: &SiteFrame) -> bool {
    match (a, b) {
        (
            SiteFrame::Enu {
                origin_lat: a0,
                origin_lon: a1,
                origin_alt: a2,
            },
            SiteFrame::Enu {
                origin_lat: b0,
                origin_lon: b1,
                origin_alt: b2,
            },
        ) => (a0 - b0).abs() < 1e-9 && (a1 - b1).abs() < 1e-9 && (a2 - b2).abs() < 1e-4,
        (SiteFrame::Arbitrary, SiteFrame::Arbitrary) => true,
        _ => false,
    }
}
