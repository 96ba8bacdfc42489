//! `swarmtwin import-site` end to end on the synthetic survey products of `site_mesh.fixtures` (a 40 m square of
//! ground in UTM 15N with a 6 x 6 x 4 m box on it): as a LAS cloud and as a DEM with an orthophoto. The imported
//! site is a site like any other: it opens, `simulate --site` flies in it, `render --site` draws it. Then the bad
//! inputs.

mod common;

use std::path::{Path, PathBuf};

use common::{assert_documented, py, run_err, run_ok, swarmtwin};
use glam::Vec3;
use site::Obstacles;

/// The fixtures' ENU origin: the square's centre (E0, N0) on the ground, so the box spans about (2..8, 1..7).
fn origin() -> String {
    py("import pyproj\nfrom site_mesh import fixtures as fx\n\
        lon, lat = pyproj.Transformer.from_crs(fx.CRS, 'EPSG:4326', always_xy=True).transform(fx.E0, fx.N0)\n\
        print(f'{lat!r},{lon!r},{fx.Z0!r}', end='')")
}

fn fixture(dir: &Path, code: &str) -> PathBuf {
    py(&format!(
        "from pathlib import Path\nfrom site_mesh import fixtures as fx\nprint({code}, end='')",
        code = code.replace("DIR", &format!("Path({:?})", dir.to_str().unwrap()))
    ))
    .into()
}

fn report(site: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(site.join("import.json")).unwrap()).unwrap()
}

#[test]
fn a_point_cloud_becomes_a_site_that_flies_and_renders() {
    let d = tempfile::tempdir().unwrap();
    let las = fixture(d.path(), "fx.write_las(DIR / 'cloud.las')");
    let site_dir = d.path().join("site");
    run_ok(
        swarmtwin()
            .args(["import-site", "--pointcloud"])
            .arg(&las)
            .args(["--origin", &origin(), "-o"])
            .arg(&site_dir),
    );
    let r = report(&site_dir);
    assert_documented("import.json", &r);
    assert_eq!(r["source"]["crs"], "EPSG:32615");
    assert_eq!(r["splats"], 161 * 161);
    assert_eq!(r["splat_kind"], "isotropic");

    let s = site::Site::open(&site_dir).unwrap();
    assert!(s.is_metric());
    assert!(s.sparse_model_path().is_none(), "no photos");
    let src = s.manifest.source.as_ref().unwrap();
    assert_eq!(
        (src.kind.as_str(), src.crs.as_str()),
        ("pointcloud", "EPSG:32615")
    );
    let g = s.geometry();
    assert!(
        (g.ground_z(5.0, 4.0) - 4.0).abs() < 0.05,
        "the box's top: {}",
        g.ground_z(5.0, 4.0)
    );
    assert!(
        g.ground_z(-10.0, -10.0).abs() < 0.05,
        "the ground: {}",
        g.ground_z(-10.0, -10.0)
    );
    assert!(!g.line_of_sight(Vec3::new(-2.0, 4.0, 2.0), Vec3::new(12.0, 4.0, 2.0)));
    assert!(g.line_of_sight(Vec3::new(-2.0, 4.0, 6.0), Vec3::new(12.0, 4.0, 6.0)));
    let splats = gaussians::read_ply(&s.splats_path()).unwrap();
    // Isotropic, sized by the 0.25 m spacing (0.7 of it), at the square's centre.
    let centre = 80 * 161 + 80;
    assert!(
        (splats.scale(centre) - Vec3::splat(0.175)).length() < 0.01,
        "{}",
        splats.scale(centre)
    );

    // The simulator flies in it, above the surface.
    let m = common::simulate_in(&site_dir, &d.path().join("run"));
    assert_eq!(m["site_collisions"], 0, "{m}");

    // The renderer draws it from a camera given (an imported site has no photos to take cameras from): red box
    // top under a nadir camera above it, green ground beside.
    let err = run_err(
        swarmtwin()
            .args(["render", "--site"])
            .arg(&site_dir)
            .arg("-o")
            .arg(d.path().join("x")),
    );
    assert!(err.contains("--cameras"), "{err}");
    let cams = d.path().join("cams.json");
    std::fs::write(
        &cams,
        r#"{"cameras": [{"name": "nadir", "width": 64, "height": 64, "fov_deg": 60.0,
            "position": [5.0, 4.0, 30.0], "look_at": [5.0, 4.0, 0.0], "up": [0.0, 1.0, 0.0]}]}"#,
    )
    .unwrap();
    let out = d.path().join("render");
    run_ok(
        swarmtwin()
            .args(["render", "--no-depth", "--site"])
            .arg(&site_dir)
            .arg("--cameras")
            .arg(&cams)
            .arg("-o")
            .arg(&out),
    );
    let png = std::fs::read_dir(out.join("rgb"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let img = image::open(&png).unwrap().to_rgb8();
    let centre = img.get_pixel(32, 32);
    let corner = img.get_pixel(2, 2);
    assert!(centre[0] > 150 && centre[1] < 90, "box red: {centre:?}");
    assert!(
        corner[1] > 120 && corner[0] < 100,
        "ground green: {corner:?}"
    );
}

#[test]
fn a_dem_with_an_orthophoto_becomes_flat_coloured_splats() {
    let d = tempfile::tempdir().unwrap();
    let dem = fixture(d.path(), "fx.write_dem(DIR / 'dem.tif', DIR / 'ortho.tif')");
    let site_dir = d.path().join("site");
    run_ok(
        swarmtwin()
            .args(["import-site", "--dem"])
            .arg(&dem)
            .arg("--ortho")
            .arg(d.path().join("ortho.tif"))
            .args(["--origin", &origin(), "-o"])
            .arg(&site_dir),
    );
    let r = report(&site_dir);
    assert_eq!(r["splat_kind"], "flat");
    assert_eq!(r["splats"], 80 * 80 - 16);
    // The heightfield at the DEM's posts, away from the box's walls (where a post's cell holds both heights):
    // the DEM's own heights, through the frame, to 0.1 m RMS.
    let posts = py("import numpy as np\nfrom site_mesh import fixtures as fx\n\
        c = -fx.SIZE / 2 + (np.arange(80) + 0.5) * 0.5\n\
        e, n = [a.ravel() for a in np.meshgrid(c, c)]\n\
        (e0, n0), (e1, n1), _ = fx.BOX\n\
        wall = (e > e0 - 0.75) & (e < e1 + 0.75) & (n > n0 - 0.75) & (n < n1 + 0.75) & ~((e > e0 + 0.75) & (e < e1 - 0.75) & (n > n0 + 0.75) & (n < n1 - 0.75))\n\
        corner = (e < -fx.SIZE / 2 + 2.5) & (n > fx.SIZE / 2 - 2.5)\n\
        keep = ~wall & ~corner & (np.abs(e) < 19) & (np.abs(n) < 19)\n\
        z = fx.dem_height(e, n) - fx.Z0\n\
        from site_mesh.survey import to_enu\n\
        import pyproj\n\
        lon, lat = pyproj.Transformer.from_crs(fx.CRS, 'EPSG:4326', always_xy=True).transform(fx.E0, fx.N0)\n\
        p = to_enu(np.column_stack([fx.E0 + e, fx.N0 + n, fx.Z0 + z]), pyproj.CRS(fx.CRS), dict(origin_lat=lat, origin_lon=lon, origin_alt=fx.Z0), 'dem')\n\
        e, n, z = p[:, 0], p[:, 1], p[:, 2]\n\
        print(';'.join(f'{a},{b},{h}' for a, b, h in zip(e[keep], n[keep], z[keep])), end='')");
    let s = site::Site::open(&site_dir).unwrap();
    let g = s.geometry();
    // The 10 % slope: 1 m up 10 m east, and the box 4 m above it.
    let sq: Vec<f64> = posts
        .split(';')
        .map(|p| {
            let v: Vec<f64> = p.split(',').map(|x| x.parse().unwrap()).collect();
            (g.ground_z(v[0] as f32, v[1] as f32) as f64 - v[2]).powi(2)
        })
        .collect();
    let rms = (sq.iter().sum::<f64>() / sq.len() as f64).sqrt();
    assert!(
        sq.len() > 5000 && rms < 0.1,
        "RMS {rms} m over {} posts",
        sq.len()
    );
    let (a, b) = (g.ground_z(-10.0, -10.0), g.ground_z(0.0, -10.0));
    assert!((b - a - 1.0).abs() < 0.05, "{a} {b}");
    assert!(
        (g.ground_z(5.0, 4.0) - (0.5 + 4.0)).abs() < 0.1,
        "{}",
        g.ground_z(5.0, 4.0)
    );
    let splats = gaussians::read_ply(&s.splats_path()).unwrap();
    let sc = splats.scale(0);
    assert!(sc.z < 0.2 * sc.x, "flat: {sc}");
}

#[test]
fn a_textured_mesh_keeps_its_walls_and_colours() {
    let d = tempfile::tempdir().unwrap();
    let obj = fixture(d.path(), "fx.write_mesh(DIR / 'scene.obj')");
    let site_dir = d.path().join("site");
    // Local metres: the mesh's own frame is the ENU frame about --origin.
    run_ok(
        swarmtwin()
            .args(["import-site", "--mesh"])
            .arg(&obj)
            .args(["--origin", "46.8,-92.0,150.0", "-o"])
            .arg(&site_dir),
    );
    let r = report(&site_dir);
    assert_eq!(r["splat_kind"], "flat");
    assert_eq!(r["source"]["colour"], "texture");
    let s = site::Site::open(&site_dir).unwrap();
    let g = s.geometry();
    assert!(
        (g.ground_z(5.0, 4.0) - 4.0).abs() < 0.05,
        "{}",
        g.ground_z(5.0, 4.0)
    );
    // The walls block a low line of sight through the box.
    assert!(!g.line_of_sight(Vec3::new(-2.0, 4.0, 2.0), Vec3::new(12.0, 4.0, 2.0)));
    let err = run_err(
        swarmtwin()
            .args(["import-site", "--mesh"])
            .arg(&obj)
            .arg("-o")
            .arg(d.path().join("nogeo")),
    );
    assert!(err.contains("--origin") && err.contains("--crs"), "{err}");
}

#[test]
fn a_3d_tileset_is_placed_by_its_transforms() {
    let d = tempfile::tempdir().unwrap();
    let ts = fixture(d.path(), "fx.write_tileset(DIR / 'tiles')");
    let origin = py(
        "from site_mesh import fixtures as fx\nprint(','.join(map(repr, fx.TILES_ORIGIN)), end='')",
    );
    let site_dir = d.path().join("site");
    run_ok(
        swarmtwin()
            .args(["import-site", "--tiles"])
            .arg(&ts)
            .args(["--origin", &origin, "-o"])
            .arg(&site_dir),
    );
    let r = report(&site_dir);
    assert_eq!(r["source"]["tiles"], 2);
    let g = site::Site::open(&site_dir).unwrap().geometry();
    assert!(
        (g.ground_z(5.0, 4.0) - 4.0).abs() < 0.05,
        "{}",
        g.ground_z(5.0, 4.0)
    );
    assert!(
        g.ground_z(-10.0, -10.0).abs() < 0.05,
        "{}",
        g.ground_z(-10.0, -10.0)
    );
}

#[test]
fn a_site_embedded_in_a_surround_keeps_its_own_surface_inside() {
    let d = tempfile::tempdir().unwrap();
    // The inner site: the middle 20 m with the box. The surround: the whole 40 m, 0.3 m higher (another datum).
    let inner_las = fixture(d.path(), "fx.write_las(DIR / 'inner.las', half=10.0)");
    let outer_las = fixture(
        d.path(),
        "fx.write_las(DIR / 'outer.las', step=0.5, dz=0.3)",
    );
    let inner = d.path().join("inner");
    run_ok(
        swarmtwin()
            .args(["import-site", "--pointcloud"])
            .arg(&inner_las)
            .args(["--origin", &origin(), "-o"])
            .arg(&inner),
    );
    let site_dir = d.path().join("composite");
    run_ok(
        swarmtwin()
            .args(["import-site", "--pointcloud"])
            .arg(&outer_las)
            .arg("--around")
            .arg(&inner)
            .arg("-o")
            .arg(&site_dir),
    );
    let r = report(&site_dir);
    let shift = &r["composite"]["icp_translation_m"];
    assert!((shift[2].as_f64().unwrap() + 0.3).abs() < 0.02, "{shift}");
    // Horizontally, flat ground pins a translation-only ICP between two 0.5 m grids only to about half a cell.
    let (dx, dy) = (shift[0].as_f64().unwrap(), shift[1].as_f64().unwrap());
    assert!(dx.abs() < 0.25 && dy.abs() < 0.25, "{shift}");
    let inner_splats = gaussians::read_ply(&inner.join("splats.ply")).unwrap();
    let splats = gaussians::read_ply(&site_dir.join("splats.ply")).unwrap();
    let outside = splats.len() - inner_splats.len();
    assert!(outside > 0 && outside < 81 * 81 - 41 * 41, "{outside}");
    // The seam: surround splats by the footprint are fainter than far ones.
    let faint = (inner_splats.len()..splats.len())
        .filter(|&i| splats.opacity(i) < 0.85)
        .count();
    assert!(faint > 0 && faint < outside, "{faint} of {outside}");
    let s = site::Site::open(&site_dir).unwrap();
    assert_eq!(
        s.manifest.source.as_ref().unwrap().around.as_deref(),
        Some(inner.as_path())
    );
    let g = s.geometry();
    assert!(
        (g.ground_z(5.0, 4.0) - 4.0).abs() < 0.05,
        "inside: the inner site's box"
    );
    assert!(
        g.ground_z(16.0, 16.0).abs() < 0.05,
        "outside: the surround, shifted onto the inner site's datum"
    );
}

#[test]
fn bad_sources_name_the_file_and_the_fix() {
    let d = tempfile::tempdir().unwrap();
    let site_dir = d.path().join("site");
    let missing = d.path().join("nope.laz");
    let err = run_err(
        swarmtwin()
            .args(["import-site", "--pointcloud"])
            .arg(&missing)
            .arg("-o")
            .arg(&site_dir),
    );
    assert!(
        err.contains("nope.laz") && err.contains("does not exist"),
        "{err}"
    );

    let las = fixture(d.path(), "fx.write_las(DIR / 'nocrs.las', with_crs=False)");
    let out = swarmtwin()
        .args(["import-site", "--pointcloud"])
        .arg(&las)
        .arg("-o")
        .arg(&site_dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nocrs.las") && err.contains("--crs"), "{err}");
    assert!(
        !site_dir.join("site.toml").exists(),
        "nothing that looks finished"
    );

    // An empty cloud, a corrupt TIFF and glb, a tileset whose content is missing: exit 2, the file named.
    let empty = fixture(d.path(), "fx.write_las(DIR / 'empty.las', empty=True)");
    let tif = d.path().join("corrupt.tif");
    std::fs::write(&tif, b"II*\0 not really a tiff").unwrap();
    let glb = d.path().join("corrupt.glb");
    std::fs::write(&glb, b"glTF\x02\0\0\0 truncated").unwrap();
    let ts = fixture(d.path(), "fx.write_tileset(DIR / 'tiles')");
    std::fs::remove_file(d.path().join("tiles/box.b3dm")).unwrap();
    for (flag, file, fix) in [
        ("--pointcloud", &empty, "non-empty"),
        ("--dem", &tif, "GeoTIFF"),
        ("--mesh", &glb, "glTF"),
        ("--tiles", &ts, "copy the whole tileset"),
    ] {
        let out = swarmtwin()
            .args(["import-site", flag])
            .arg(file)
            .args(["--origin", "46.8,-92.0,150.0", "-o"])
            .arg(d.path().join("bad"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag}: {err}");
        let named = if flag == "--tiles" {
            "box.b3dm"
        } else {
            file.file_name().unwrap().to_str().unwrap()
        };
        assert!(err.contains(named) && err.contains(fix), "{flag}: {err}");
    }

    // No source, or two.
    let err = run_err(swarmtwin().args(["import-site", "-o"]).arg(&site_dir));
    assert!(
        err.contains("--pointcloud") || err.contains("--dem"),
        "{err}"
    );
    let err = run_err(
        swarmtwin()
            .args(["import-site", "--pointcloud"])
            .arg(&las)
            .arg("--dem")
            .arg(&las)
            .arg("-o")
            .arg(&site_dir),
    );
    assert!(err.contains("cannot be used with"), "{err}");
}
