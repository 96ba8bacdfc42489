//! `swarmtwin mesh` end to end on a synthetic site of known geometry: splats laid on a ground plane and the faces of
//! a box, seen from a drone-survey-like set of cameras; the collision mesh must come back on those surfaces. Then
//! the site as `simulate --site` and `render --site` load it, and the manifest's validation errors.

mod common;

use std::path::Path;

use common::{run_ok, swarmtwin};
use glam::{DQuat, DVec3, Quat, Vec3};
use sparse_model::{CamFromWorld, Camera, CameraModel, Image, ModelFormat, Point3D, SparseModel};

const BOX_LO: Vec3 = Vec3::new(2.0, 1.0, 0.0);
const BOX_HI: Vec3 = Vec3::new(8.0, 7.0, 4.0);
const GROUND: f32 = 16.0;

/// The true surfaces as a mesh: the ground square and the box's top and sides.
fn truth() -> site::SiteMesh {
    let g = GROUND;
    let mut v = vec![
        Vec3::new(-g, -g, 0.0),
        Vec3::new(g, -g, 0.0),
        Vec3::new(g, g, 0.0),
        Vec3::new(-g, g, 0.0),
    ];
    let mut t = vec![[0, 1, 2], [0, 2, 3]];
    // The box without its bottom face (the first two triangles of the cuboid).
    let cube = splat_render::TriangleMesh::cuboid(BOX_LO, BOX_HI, Vec3::ONE);
    v.extend(&cube.positions);
    t.extend(cube.triangles[2..].iter().map(|f| f.map(|i| i + 4)));
    site::SiteMesh::from_triangles(v, t, "truth").unwrap()
}

/// Flat splats (0.2 m discs, 1 cm thick) every 0.2 m on the ground and the box, in a checker of two colours.
fn splats() -> gaussians::Gaussians {
    let mut g = gaussians::Gaussians::with_degree(0);
    let step = 0.2f32;
    let mut add = |p: Vec3, normal: Vec3| {
        let rot = Quat::from_rotation_arc(Vec3::Z, normal);
        let checker = ((p.x / 2.0).floor() + (p.y / 2.0).floor() + (p.z / 2.0).floor()) as i32 & 1;
        let rgb = if checker == 0 {
            [0.8, 0.6, 0.3]
        } else {
            [0.2, 0.5, 0.7]
        };
        let dc = rgb.map(|c| (c - 0.5) / 0.282_094_8);
        g.push(
            p,
            Vec3::new(0.2f32.ln(), 0.2f32.ln(), 0.01f32.ln()),
            rot,
            4.0,
            &[dc],
        );
    };
    let n = (2.0 * GROUND / step) as i32;
    for i in 0..=n {
        for j in 0..=n {
            let p = Vec3::new(-GROUND + i as f32 * step, -GROUND + j as f32 * step, 0.0);
            let inside = p.x > BOX_LO.x && p.x < BOX_HI.x && p.y > BOX_LO.y && p.y < BOX_HI.y;
            if !inside {
                add(p, Vec3::Z);
            }
        }
    }
    let size = BOX_HI - BOX_LO;
    let (nx, ny, nz) = (
        (size.x / step) as i32,
        (size.y / step) as i32,
        (size.z / step) as i32,
    );
    for i in 0..=nx {
        for j in 0..=ny {
            add(
                BOX_LO + Vec3::new(i as f32 * step, j as f32 * step, size.z),
                Vec3::Z,
            );
        }
    }
    for k in 0..=nz {
        let z = k as f32 * step;
        for i in 0..=nx {
            let x = BOX_LO.x + i as f32 * step;
            add(Vec3::new(x, BOX_LO.y, z), -Vec3::Y);
            add(Vec3::new(x, BOX_HI.y, z), Vec3::Y);
        }
        for j in 0..=ny {
            let y = BOX_LO.y + j as f32 * step;
            add(Vec3::new(BOX_LO.x, y, z), -Vec3::X);
            add(Vec3::new(BOX_HI.x, y, z), Vec3::X);
        }
    }
    // Floaters: blobs in free air over the ground, as a trainer leaves them between survey cameras and the scene.
    for p in FLOATERS {
        add(p, Vec3::Z);
    }
    g
}

/// Splats in free air, 5 m and more over the ground (the box's roof is at 4 m, 3 m away).
const FLOATERS: [Vec3; 3] = [
    Vec3::new(-6.0, -6.0, 8.0),
    Vec3::new(10.0, -8.0, 9.0),
    Vec3::new(-8.0, 6.0, 5.0),
];

/// COLMAP camera-from-world looking from `c` at `t` (z up in the world, image y down).
fn look_at(c: DVec3, t: DVec3) -> CamFromWorld {
    let z = (t - c).normalize();
    let up = if z.z.abs() > 0.99 { DVec3::Y } else { DVec3::Z };
    let x = z.cross(up).normalize();
    let y = z.cross(x);
    let r = glam::DMat3::from_cols(x, y, z).transpose();
    CamFromWorld::new(DQuat::from_mat3(&r), -(r * c))
}

/// A site folder: a metric ENU frame, a sparse model of a 4 x 4 nadir survey at 25 m plus 8 oblique views, the
/// splats.
fn write_site(dir: &Path, with_splats: bool) {
    let mut model = SparseModel::default();
    model.cameras.insert(
        1,
        Camera {
            id: 1,
            model: CameraModel::Pinhole,
            width: 320,
            height: 240,
            params: vec![200.0, 200.0, 160.0, 120.0],
        },
    );
    let mut poses = Vec::new();
    for i in 0..4 {
        for j in 0..4 {
            let (x, y) = (-9.0 + 6.0 * i as f64, -9.0 + 6.0 * j as f64);
            poses.push(look_at(DVec3::new(x, y, 25.0), DVec3::new(x, y + 0.5, 0.0)));
        }
    }
    // Oblique views on a ring around the box: every wall is seen squarely by at least two of them (the TSDF keeps
    // what two views saw).
    for k in 0..8 {
        let a = k as f64 * std::f64::consts::TAU / 8.0;
        poses.push(look_at(
            DVec3::new(5.0 + 14.0 * a.cos(), 4.0 + 14.0 * a.sin(), 12.0),
            DVec3::new(5.0, 4.0, 1.0),
        ));
    }
    for (k, p) in poses.into_iter().enumerate() {
        let id = k as u32 + 1;
        model.images.insert(
            id,
            Image {
                id,
                camera_id: 1,
                name: format!("img_{k:03}.png"),
                cam_from_world: p,
                points2d: vec![],
            },
        );
    }
    for k in 0..64u64 {
        let (x, y) = ((k % 8) as f64 * 4.0 - 14.0, (k / 8) as f64 * 4.0 - 14.0);
        model.points3d.insert(
            k + 1,
            Point3D {
                id: k + 1,
                xyz: DVec3::new(x, y, 0.0),
                rgb: [128, 128, 128],
                error: 0.5,
                track: vec![],
            },
        );
    }
    let sparse = dir.join("sparse/0");
    std::fs::create_dir_all(&sparse).unwrap();
    model.write(&sparse, ModelFormat::Binary).unwrap();
    std::fs::write(
        dir.join("reconstruct.json"),
        r#"{"frame": {"type": "enu", "origin_lat": 46.84, "origin_lon": -91.99, "origin_alt": 150.0}}"#,
    )
    .unwrap();
    if with_splats {
        gaussians::write_ply(&dir.join("splats.ply"), &splats(), &["synthetic test site"]).unwrap();
    }
}

fn mesh_cmd(site: &Path) -> std::process::Command {
    let mut c = swarmtwin();
    c.arg("mesh").arg(site).args([
        "--voxel-m",
        "0.2",
        "--max-triangles",
        "40000",
        "--view-size",
        "320",
    ]);
    c
}

#[test]
fn synthetic_site_comes_back_as_its_surfaces() {
    let d = tempfile::tempdir().unwrap();
    let site_dir = d.path().join("site");
    write_site(&site_dir, true);
    run_ok(&mut mesh_cmd(&site_dir));

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(site_dir.join("mesh.json")).unwrap())
            .unwrap();
    common::assert_documented("mesh.json", &report);
    for key in ["triangles", "vertices", "seconds", "views"] {
        assert!(report.get(key).is_some(), "mesh.json lacks {key}: {report}");
    }
    assert!(report["triangles"].as_u64().unwrap() <= 40_000);
    let kinds = &report["views_by_kind"];
    assert_eq!(
        (kinds["train"].as_u64(), kinds["oblique"].as_u64()),
        (Some(24), Some(12)),
        "{report}"
    );
    assert!(kinds["nadir"].as_u64().unwrap() >= 4, "{report}");
    for f in [
        "collision.ply",
        "collision.glb",
        "heightfield.bin",
        "site.toml",
        "mesh/top_view.png",
        "mesh/orthophoto.png",
        "mesh/views.json",
    ] {
        assert!(site_dir.join(f).is_file(), "{f} missing");
    }

    // Accuracy: every vertex lies on a true surface (voxel 0.2 m; tolerance stated in metres).
    let truth = truth();
    let mesh = site::SiteMesh::load(&site_dir.join("collision.ply")).unwrap();
    let (vertices, _) = mesh.triangles();
    let mut dist: Vec<f32> = vertices.iter().map(|v| truth.distance(*v)).collect();
    dist.sort_by(f32::total_cmp);
    let (median, p95) = (dist[dist.len() / 2], dist[dist.len() * 95 / 100]);
    // Tolerance: half a voxel (median) and 1.5 voxels (95 %), voxel 0.2 m; the splats are 0.2 m discs whose
    // median depth is their centre's, a few cm off the surface when seen obliquely.
    assert!(median < 0.1 && p95 < 0.3, "median {median} m, 95 % {p95} m");
    // Completeness: the roof, the walls and the ground around the box are there.
    for p in [
        Vec3::new(5.0, 4.0, 4.0),
        Vec3::new(3.0, 6.0, 4.0),
        Vec3::new(2.0, 4.0, 2.0),
        Vec3::new(8.0, 4.0, 2.0),
        Vec3::new(5.0, 1.0, 2.0),
        Vec3::new(-6.0, -6.0, 0.0),
        Vec3::new(10.0, -3.0, 0.0),
    ] {
        assert!(
            mesh.distance(p) < 0.25,
            "no surface near {p}: {}",
            mesh.distance(p)
        );
    }

    // The floaters are left out of what the site renders, and only they.
    let floaters = &report["floaters"];
    assert_eq!(floaters["removed"], 3, "{report}");
    assert_eq!(floaters["rendered"], "splats_clean.ply", "{report}");
    let trained = gaussians::read_ply(&site_dir.join("splats.ply")).unwrap();
    let clean = gaussians::read_ply(&site_dir.join("splats_clean.ply")).unwrap();
    assert_eq!(clean.len(), trained.len() - 3);
    assert!(FLOATERS.iter().all(|f| !clean.means.contains(f)));
    assert_eq!(
        site::splats_file(&site_dir),
        Some(site_dir.join("splats_clean.ply"))
    );

    // The site loads as one validated whole; the heightfield follows the roof and the ground.
    let s = site::Site::open(&site_dir).unwrap();
    assert_eq!(s.splats_path(), site_dir.join("splats_clean.ply"));
    assert!(s.is_metric());
    let g = s.geometry();
    use site::Obstacles;
    assert!(
        (g.ground_z(5.0, 4.0) - 4.0).abs() < 0.2,
        "{}",
        g.ground_z(5.0, 4.0)
    );
    assert!(
        g.ground_z(-8.0, -8.0).abs() < 0.2,
        "{}",
        g.ground_z(-8.0, -8.0)
    );
    assert!(!g.line_of_sight(Vec3::new(0.0, 4.0, 2.0), Vec3::new(10.0, 4.0, 2.0)));
    assert!(g.line_of_sight(Vec3::new(0.0, 4.0, 6.0), Vec3::new(10.0, 4.0, 6.0)));

    // The simulator flies in it: placed above the surface, no contact at the default altitude.
    let m = common::simulate_in(&site_dir, &d.path().join("run"));
    assert_eq!(m["site_collisions"], 0, "{m}");
    assert!(
        m["min_height_above_ground_m"].as_f64().unwrap() > 5.0,
        "{m}"
    );

    // The renderer takes the site too.
    let r = d.path().join("render");
    run_ok(
        swarmtwin()
            .args([
                "render",
                "--show-collision-mesh",
                "--width",
                "160",
                "--site",
            ])
            .arg(&site_dir)
            .arg("-o")
            .arg(&r),
    );
    assert_eq!(std::fs::read_dir(r.join("rgb")).unwrap().count(), 24);

    // The Python package's `Site` answers as the library does, and renders what `swarmtwin render` renders.
    python_site_matches_the_library(&site_dir, d.path());

    // Trained again after the mesh: the new splats render (floaters and all) until `mesh` runs again.
    let retrained = site_dir.join("splats.ply");
    let kept = std::fs::read(&retrained).unwrap();
    gaussians::write_ply(&retrained, &trained, &["trained again"]).unwrap();
    assert_eq!(site::splats_file(&site_dir), Some(retrained.clone()));
    std::fs::write(&retrained, &kept).unwrap();
    assert_eq!(
        site::splats_file(&site_dir),
        Some(site_dir.join("splats_clean.ply")),
        "a copy of the same splats (a new modification time) is no retraining"
    );

    // Its floater-free splats gone: refused, naming the field and the stage that writes them.
    let clean = site_dir.join("splats_clean.ply");
    let bytes = std::fs::read(&clean).unwrap();
    std::fs::remove_file(&clean).unwrap();
    let e = site::Site::open(&site_dir).err().unwrap().to_string();
    assert!(
        e.contains("files.splats") && e.contains("swarmtwin mesh"),
        "{e}"
    );
    std::fs::write(&clean, bytes).unwrap();

    // A manifest that no longer agrees with the site is refused, naming the file and the fix.
    let manifest = site_dir.join("site.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    std::fs::write(
        &manifest,
        text.replace("origin_alt = 150.0", "origin_alt = 160.0"),
    )
    .unwrap();
    let e = site::Site::open(&site_dir).err().unwrap().to_string();
    assert!(
        e.contains("site.toml") && e.contains("swarmtwin mesh"),
        "{e}"
    );
    let out = swarmtwin()
        .args(["simulate", "fission_fusion", "--no-plots", "--site"])
        .arg(&site_dir)
        .arg("-o")
        .arg(d.path().join("run2"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("differs from"));
    std::fs::write(&manifest, &text).unwrap();
    std::fs::remove_file(site_dir.join("heightfield.bin")).unwrap();
    let e = site::Site::open(&site_dir).err().unwrap().to_string();
    assert!(
        e.contains("files.heightfield") && e.contains("does not exist"),
        "{e}"
    );
    std::fs::write(&manifest, "format = 1\nunits = 3\n").unwrap();
    let e = site::Site::open(&site_dir).err().unwrap().to_string();
    assert!(e.contains("site.toml"), "{e}");
}

/// `swarmtwin.Site` (the Python package, installed by `make setup`) on `site_dir`: its ray casts, ground heights,
/// heights above ground and lines of sight equal the library's; its renders equal `swarmtwin render --site`'s
/// PNGs for the same CAMERAS.json, pixel for pixel (RGB) and step for step (16-bit depth).
fn python_site_matches_the_library(site_dir: &Path, tmp: &Path) {
    use site::Obstacles;
    let g = site::Site::open(site_dir).unwrap().geometry();
    let origins: Vec<[f64; 3]> = (0..40)
        .map(|k| {
            let k = k as f64;
            [-12.0 + 0.6 * k, -5.0 + 0.37 * k, 1.0 + 0.3 * k]
        })
        .collect();
    let dirs: Vec<[f64; 3]> = (0..40)
        .map(|k| {
            let a = k as f64 * 0.7;
            [a.cos() * 0.6, a.sin() * 0.6, -0.5]
        })
        .collect();
    let cams = tmp.join("cams.json");
    std::fs::write(
        &cams,
        r#"{"cameras": [
          {"name": "a", "width": 96, "height": 64, "fov_deg": 80, "position": [-10, -12, 14], "look_at": [5, 4, 0]},
          {"name": "b", "width": 96, "height": 64, "fov_deg": 60, "position": [16, 4, 6], "look_at": [5, 4, 2]}]}"#,
    )
    .unwrap();
    let out = tmp.join("py");
    std::fs::create_dir_all(&out).unwrap();
    let code = format!(
        r#"
import json, numpy as np, swarmtwin
s = swarmtwin.Site({site:?})
o = np.array({o:?}); d = np.array({d:?})
b = o + 3.0 * d
res = dict(ray=[None if not np.isfinite(x) else float(x) for x in s.ray_cast(o, d, 50.0)],
           ground=s.ground_z(o[:, :2]).tolist(), hag=s.height_above_ground(o).tolist(),
           los=s.line_of_sight(o, b).tolist())
rgb, depth = s.render({cams:?})
open({rgb:?}, "wb").write(rgb.tobytes()); open({depth:?}, "wb").write(depth.astype("<f4").tobytes())
res["shape"] = list(rgb.shape)
from swarmtwin.envs import ConfrontationEnv
e = ConfrontationEnv(site={site:?}, render_mode="rgb_array", render_size=(64, 48))
e.reset(seed=0)
cam = e.render()
(x, y, z), psi = e._env.agent_poses()[0]
p = np.deg2rad(20.0)
look = [x + np.cos(psi) * np.cos(p), y + np.sin(psi) * np.cos(p), z - np.sin(p)]
ref, _ = s.render([dict(width=64, height=48, fov_deg=90.0, position=[x, y, z], look_at=look)])
res["camera_frame"] = [list(cam.shape), bool(np.array_equal(cam, ref[0]))]
cpu, _ = swarmtwin.Site({site:?}, renderer="cpu").render({cams:?})
gpu, _ = swarmtwin.Site({site:?}, renderer="gpu").render({cams:?})
res["cpu_equals_auto"] = bool(np.array_equal(cpu, rgb))
res["cpu_vs_gpu"] = float(np.abs(cpu.astype(float) - gpu.astype(float)).mean())
try:
    swarmtwin.Site({site:?}, renderer="vulkan")
    res["bad_renderer"] = None
except ValueError as e:
    res["bad_renderer"] = str(e)
print(json.dumps(res))
"#,
        site = site_dir.display().to_string(),
        o = origins,
        d = dirs,
        cams = cams.display().to_string(),
        rgb = out.join("rgb.bin").display().to_string(),
        depth = out.join("depth.bin").display().to_string(),
    );
    let res: serde_json::Value = serde_json::from_str(&common::py(&code)).unwrap();
    let v3 = |p: &[f64; 3]| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
    // The library answers in f32; JSON carries them as f64 (compared back in f32: serde_json's default float
    // parser may be one f64 ulp off).
    let f = |v: &serde_json::Value| v.as_f64().map(|x| x as f32);
    for (k, (o, d)) in origins.iter().zip(&dirs).enumerate() {
        let hit = g.ray_cast(v3(o), v3(d).normalize(), 50.0);
        assert_eq!(f(&res["ray"][k]), hit, "ray {k}");
        assert_eq!(
            f(&res["ground"][k]),
            Some(g.ground_z(o[0] as f32, o[1] as f32))
        );
        assert_eq!(f(&res["hag"][k]), Some(g.height_above_ground(v3(o))));
        let b = [o[0] + 3.0 * d[0], o[1] + 3.0 * d[1], o[2] + 3.0 * d[2]];
        assert_eq!(
            res["los"][k].as_bool().unwrap(),
            g.line_of_sight(v3(o), v3(&b)),
            "line of sight {k}"
        );
    }
    assert!(res["ray"].as_array().unwrap().iter().any(|x| x.is_f64()));
    assert_eq!(res["shape"], serde_json::json!([2, 64, 96, 3]));
    // The environment in this site renders its sub-swarm's first UAV's camera (20 degrees below its heading),
    // not the top view.
    assert_eq!(res["camera_frame"][0], serde_json::json!([48, 64, 3]));
    assert_eq!(res["camera_frame"][1], true, "{}", res["camera_frame"]);
    // renderer="cpu" is what auto picks on a CPU adapter; the wgpu path draws the same frames to rounding.
    if splat_render::GpuContext::new().is_ok_and(|c| c.is_cpu()) {
        assert_eq!(res["cpu_equals_auto"], true);
    }
    let diff = res["cpu_vs_gpu"].as_f64().unwrap();
    assert!(diff < 0.5, "mean |cpu - gpu| {diff} of 255");
    let bad = res["bad_renderer"].as_str().unwrap_or("");
    assert!(bad.contains("auto, gpu, cpu"), "{bad}");
    let cli = tmp.join("cli_render");
    run_ok(
        swarmtwin()
            .args(["render", "--site"])
            .arg(site_dir)
            .arg("--cameras")
            .arg(&cams)
            .arg("-o")
            .arg(&cli),
    );
    let rgb = std::fs::read(out.join("rgb.bin")).unwrap();
    let depth: Vec<f32> = std::fs::read(out.join("depth.bin"))
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let n = 96 * 64;
    for (k, name) in ["a", "b"].iter().enumerate() {
        let png = image::open(cli.join(format!("rgb/{name}.png")))
            .unwrap()
            .to_rgb8();
        assert!(
            png.as_raw()[..] == rgb[k * n * 3..(k + 1) * n * 3],
            "camera {name}: the package's RGB differs from swarmtwin render's"
        );
        let dpng = image::open(cli.join(format!("depth/{name}.png")))
            .unwrap()
            .to_luma16();
        let ours = splat_render::image_io::depth_to_u16(&depth[k * n..(k + 1) * n], 0.01);
        assert!(
            dpng.as_raw()[..] == ours[..],
            "camera {name}: the package's depth differs from swarmtwin render's"
        );
        assert!(ours.iter().any(|&d| d > 0), "camera {name} sees the site");
    }
}

#[test]
fn a_site_without_splats_says_to_train() {
    let d = tempfile::tempdir().unwrap();
    write_site(d.path(), false);
    let out = mesh_cmd(d.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("swarmtwin train"), "{err}");
    assert!(!d.path().join("collision.ply").exists());
    // A clearance that is no height is refused before any work, naming the flag.
    let out = mesh_cmd(d.path())
        .args(["--floater-clearance-m", "nan"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--floater-clearance-m"), "{err}");
}
