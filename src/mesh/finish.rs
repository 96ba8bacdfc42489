//! The last step of building a site, shared by `mesh` and `import-site`: the heightfield, the floaters left out
//! of the splats the site renders, the orthophoto and top view, and `site.toml`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use glam::Vec3;
use site::{Bounds, GroundRange, Heightfield, SiteFiles, SiteManifest, SiteMesh};
use splat_render::{Camera, Intrinsics, RenderSettings, RendererKind, SceneRenderer};

use super::percentile;

/// A high nadir camera whose image covers `[lo, hi]` (x east to the right, north up): near-orthographic (the
/// camera stands 20 extents above the ground, so a 15 m tree 75 m from the centre leans by 0.4 m).
pub fn orthographic_camera(lo: glam::Vec2, hi: glam::Vec2, ground_z: f32, max_side: u32) -> Camera {
    let size = (hi - lo).max(glam::Vec2::splat(1e-3));
    let (w, h) = if size.x >= size.y {
        (
            max_side,
            ((max_side as f32 * size.y / size.x).round() as u32).max(1),
        )
    } else {
        (
            ((max_side as f32 * size.x / size.y).round() as u32).max(1),
            max_side,
        )
    };
    let dist = 20.0 * size.max_element();
    let f = w as f32 * dist / size.x;
    let centre = (lo + hi) * 0.5;
    let intr = Intrinsics {
        fx: f,
        fy: h as f32 * dist / size.y,
        cx: w as f32 * 0.5,
        cy: h as f32 * 0.5,
        width: w,
        height: h,
    };
    Camera::look_at(
        Vec3::new(centre.x, centre.y, ground_z + dist),
        Vec3::new(centre.x, centre.y, ground_z),
        Vec3::Y,
        intr,
    )
    .expect("a nadir camera with north up is well defined")
}

/// What [`finish_site`] made.
pub(crate) struct Finished {
    pub heightfield: Heightfield,
    pub top_view: PathBuf,
    pub orthophoto: PathBuf,
    pub seconds_heightfield: f64,
    /// The splats site.toml names (relative to the site).
    pub splats_file: String,
    /// How many splats were floaters, when they were culled.
    pub floaters: Option<usize>,
}

/// The splats to leave the floaters out of ([`site::floaters`]), and the clearance over the surface.
pub(crate) struct Cull<'a> {
    pub splats: &'a gaussians::Gaussians,
    pub clearance: f32,
}

/// Where a site comes from, as its manifest records it, and what to leave out of its splats.
pub(crate) struct Origin<'a> {
    /// The photo site's COLMAP model (relative to the site), if any.
    pub sparse_model: Option<PathBuf>,
    /// The survey product of an imported site.
    pub source: Option<site::manifest::SiteSource>,
    /// The trained splats to leave the floaters out of (a photo site).
    pub cull: Option<Cull<'a>>,
}

/// The last step of building a site, shared by `mesh` and `import-site`, once SITE/collision.ply exists: the
/// heightfield sampled from the collision mesh, the floaters left out of the splats (with `origin.cull`), an
/// orthophoto (a nadir render of the splats over the mesh's extent, looking down from above `ground_z`) and the
/// mesh's top view in SITE/mesh/, and SITE/site.toml.
pub(crate) fn finish_site(
    site: &Path,
    frame: sparse_model::SiteFrame,
    cell: f64,
    ground_z: f32,
    (renderer, kind): (&mut SceneRenderer, RendererKind),
    origin: Origin<'_>,
) -> Result<Finished> {
    let Origin {
        sparse_model,
        source,
        cull,
    } = origin;
    let t_hf = Instant::now();
    let collision = site.join("collision.ply");
    let mesh = SiteMesh::load(&collision)?;
    let hf = Heightfield::from_mesh(&mesh, cell)?;
    let hf_path = site.join("heightfield.bin");
    hf.write(&hf_path)
        .with_context(|| format!("writing {}", hf_path.display()))?;
    let seconds_heightfield = t_hf.elapsed().as_secs_f64();
    // The floaters go before anything renders the site (the orthophoto looks down through them).
    let (splats_file, floaters) = match cull {
        Some(c) => {
            let out = site::floaters(&hf, &c.splats.means, c.clearance);
            let removed = out.iter().filter(|f| **f).count();
            let keep: Vec<bool> = out.iter().map(|f| !f).collect();
            let kept = c.splats.select(&keep);
            let path = site.join(site::SITE_SPLATS);
            let note = format!("the trained splats less {removed} floaters (swarmtwin mesh)");
            gaussians::write_ply(&path, &kept, &["frame ENU z-up metres", &note])
                .with_context(|| format!("writing {}", path.display()))?;
            *renderer = SceneRenderer::new(kind, &kept, Vec::new())?;
            (site::SITE_SPLATS.to_string(), Some(removed))
        }
        None => (site::TRAINED_SPLATS.to_string(), None),
    };
    let splats_from_sha256 = floaters
        .is_some()
        .then(|| site::file_sha256(&site.join(site::TRAINED_SPLATS)))
        .flatten();
    let (lo, hi) = mesh.bounds();
    let (z_min, z_max) = hf.height_range();
    let mesh_dir = site.join("mesh");
    std::fs::create_dir_all(&mesh_dir)
        .with_context(|| format!("creating {}", mesh_dir.display()))?;
    let ortho = orthographic_camera(lo.truncate(), hi.truncate(), ground_z, 1024);
    let frames = renderer.render(&[ortho], &RenderSettings::default(), &[])?;
    let ortho_path = mesh_dir.join("orthophoto.png");
    splat_render::image_io::write_rgb_png(&frames[0], &ortho_path)?;
    let top_path = mesh_dir.join("top_view.png");
    write_top_view(kind, &mesh, ortho, &top_path)?;
    let manifest = SiteManifest {
        format: site::manifest::FORMAT,
        units: SiteManifest::units_for(&frame).into(),
        frame,
        files: SiteFiles {
            sparse_model,
            splats: splats_file.clone().into(),
            splats_from_sha256,
            collision_mesh: "collision.ply".into(),
            collision_glb: Some("collision.glb".into()),
            heightfield: "heightfield.bin".into(),
            orthophoto: Some("mesh/orthophoto.png".into()),
        },
        bounds: Bounds {
            min: lo.to_array(),
            max: hi.to_array(),
        },
        ground: GroundRange { z_min, z_max, cell },
        source,
    };
    manifest
        .write(site)
        .with_context(|| format!("writing {}", SiteManifest::path(site).display()))?;
    Ok(Finished {
        heightfield: hf,
        top_view: top_path,
        orthophoto: ortho_path,
        seconds_heightfield,
        splats_file,
        floaters,
    })
}

/// The collision mesh seen from above, flat-shaded and coloured by height (blue low, through green and yellow, to
/// red high, between the 2nd and 98th percentile of the vertex heights), as a screenshot of the mesh.
fn write_top_view(
    renderer: RendererKind,
    mesh: &SiteMesh,
    camera: Camera,
    path: &Path,
) -> Result<()> {
    const BANDS: usize = 12;
    let (positions, triangles) = mesh.triangles();
    let mut zs: Vec<f32> = positions.iter().map(|p| p.z).collect();
    let (z0, z1) = (percentile(&mut zs, 0.02), percentile(&mut zs, 0.98));
    let mut bands: Vec<Vec<[u32; 3]>> = vec![Vec::new(); BANDS];
    for t in &triangles {
        let z = t.iter().map(|&i| positions[i as usize].z).sum::<f32>() / 3.0;
        let b = (((z - z0) / (z1 - z0).max(1e-6)) * BANDS as f32).clamp(0.0, BANDS as f32 - 1.0);
        bands[b as usize].push(*t);
    }
    let ramp = |u: f32| {
        let stops = [
            Vec3::new(0.2, 0.35, 0.8),
            Vec3::new(0.2, 0.7, 0.5),
            Vec3::new(0.95, 0.9, 0.35),
            Vec3::new(0.85, 0.3, 0.2),
        ];
        let x = u.clamp(0.0, 1.0) * 3.0;
        let k = (x.floor() as usize).min(2);
        stops[k].lerp(stops[k + 1], x - k as f32)
    };
    let meshes: Vec<splat_render::TriangleMesh> = bands
        .into_iter()
        .enumerate()
        .filter(|(_, t)| !t.is_empty())
        .map(|(k, triangles)| splat_render::TriangleMesh {
            positions: positions.clone(),
            triangles,
            colour: ramp((k as f32 + 0.5) / BANDS as f32),
        })
        .collect();
    let empty = gaussians::Gaussians::placeholder(camera.centre());
    let mut r = SceneRenderer::new(renderer, &empty, meshes)?;
    let settings = RenderSettings {
        background: Vec3::new(1.0, 1.0, 1.0),
        ..Default::default()
    };
    let frames = r.render(&[camera], &settings, &[])?;
    splat_render::image_io::write_rgb_png(&frames[0], path)
        .with_context(|| format!("writing {}", path.display()))
}
