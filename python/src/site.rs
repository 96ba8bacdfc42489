//! A reconstructed site from Python: collision queries, heightfield, renders of its splats.

use std::path::PathBuf;
use std::sync::Arc;

use crate::common::*;
use numpy::{
    PyArray1, PyArray3, PyArray4, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use site::Obstacles;

/// A reconstructed site (`SITE_DIR/site.toml`, from `swarmtwin mesh`): queries on its collision mesh and
/// heightfield, and renders of its splats.
#[pyclass(module = "swarmtwin._native")]
pub(crate) struct Site {
    dir: PathBuf,
    geometry: Arc<dyn Obstacles>,
    scene: Option<swarmtwin::render::Scene>,
    show_collision_mesh: bool,
    renderer: splat_render::RendererKind,
}

pub(crate) fn points<'py>(
    a: &PyReadonlyArray2<'py, f64>,
    cols: usize,
    what: &str,
) -> PyResult<Vec<f64>> {
    if a.shape().len() != 2 || a.shape()[1] != cols {
        return Err(value_error(format!(
            "{what}: expected shape (N, {cols}), got {:?}",
            a.shape()
        )));
    }
    let v = a.as_slice().map_err(value_error)?.to_vec();
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        return Err(value_error(format!(
            "{what}: value at flat index {k} is not finite"
        )));
    }
    Ok(v)
}

/// `f` of every row of an `(N, cols)` array, as an `(N,)` array.
pub(crate) fn per_row<'py, T: numpy::Element>(
    py: Python<'py>,
    a: &PyReadonlyArray2<'py, f64>,
    cols: usize,
    what: &str,
    f: impl Fn(&[f64]) -> T,
) -> PyResult<Bound<'py, PyArray1<T>>> {
    let p = points(a, cols, what)?;
    Ok(PyArray1::from_vec(
        py,
        p.chunks_exact(cols).map(f).collect(),
    ))
}

pub(crate) fn v3(c: &[f64]) -> glam::Vec3 {
    glam::Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)
}

#[pymethods]
impl Site {
    #[new]
    #[pyo3(signature = (path, show_collision_mesh=false, renderer="auto"))]
    fn new(path: PathBuf, show_collision_mesh: bool, renderer: &str) -> PyResult<Self> {
        let renderer = renderer.parse().map_err(value_error)?;
        let s = site::Site::open(&path).map_err(value_error)?;
        Ok(Self {
            geometry: s.geometry(),
            dir: path,
            scene: None,
            show_collision_mesh,
            renderer,
        })
    }

    #[getter]
    fn path(&self) -> PathBuf {
        self.dir.clone()
    }

    /// Distance along each unit direction to the first hit, up to `max_distance` (inf where nothing is hit).
    fn ray_cast<'py>(
        &self,
        py: Python<'py>,
        origins: PyReadonlyArray2<'py, f64>,
        directions: PyReadonlyArray2<'py, f64>,
        max_distance: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let o = points(&origins, 3, "origins")?;
        let d = points(&directions, 3, "directions")?;
        if o.len() != d.len() {
            return Err(value_error(
                "origins and directions must have the same number of rows",
            ));
        }
        if max_distance.is_nan() || max_distance <= 0.0 {
            return Err(value_error("max_distance must be positive"));
        }
        let g = &self.geometry;
        let out: Vec<f64> = py.detach(|| {
            o.chunks_exact(3)
                .zip(d.chunks_exact(3))
                .map(|(o, d)| {
                    let dir = v3(d).normalize_or_zero();
                    g.ray_cast(v3(o), dir, max_distance as f32)
                        .map_or(f64::INFINITY, |t| t as f64)
                })
                .collect()
        });
        Ok(PyArray1::from_vec(py, out))
    }

    /// Height of the top surface (terrain, roofs, canopy) under each `(x, y)`.
    fn ground_z<'py>(
        &self,
        py: Python<'py>,
        xy: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        per_row(py, &xy, 2, "xy", |c| {
            self.geometry.ground_z(c[0] as f32, c[1] as f32) as f64
        })
    }

    /// Height of each point above `ground_z`.
    fn height_above_ground<'py>(
        &self,
        py: Python<'py>,
        points_: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        per_row(py, &points_, 3, "points", |c| {
            self.geometry.height_above_ground(v3(c)) as f64
        })
    }

    /// Whether nothing blocks the straight line between each `a` and `b`.
    fn line_of_sight<'py>(
        &self,
        py: Python<'py>,
        a: PyReadonlyArray2<'py, f64>,
        b: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let a = points(&a, 3, "a")?;
        let b = points(&b, 3, "b")?;
        if a.len() != b.len() {
            return Err(value_error("a and b must have the same number of rows"));
        }
        let g = &self.geometry;
        let out: Vec<bool> = py.detach(|| {
            a.chunks_exact(3)
                .zip(b.chunks_exact(3))
                .map(|(a, b)| g.line_of_sight(v3(a), v3(b)))
                .collect()
        });
        Ok(PyArray1::from_vec(py, out))
    }

    /// Render cameras given as `CAMERAS.json` text (on the path `renderer` chose at construction): `(rgb uint8 [N,H,W,3], depth float32
    /// [N,H,W])`, depth the expected camera-z (0 where nothing was hit), every camera the same size.
    #[pyo3(signature = (cameras_json, background=(0.0, 0.0, 0.0), near=0.01, batch=20))]
    #[allow(clippy::type_complexity)]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        cameras_json: &str,
        background: (f32, f32, f32),
        near: f32,
        batch: usize,
    ) -> PyResult<(Bound<'py, PyArray4<u8>>, Bound<'py, PyArray3<f32>>)> {
        let cams = splat_render::cameras::parse_cameras_json(
            cameras_json,
            std::path::Path::new("<cameras argument>"),
        )
        .map_err(value_error)?;
        let (w, h) = (cams[0].camera.width, cams[0].camera.height);
        if let Some(c) = cams
            .iter()
            .find(|c| (c.camera.width, c.camera.height) != (w, h))
        {
            return Err(value_error(format!(
                "camera {} is {}x{} but the first is {w}x{h}: render cameras of one size per call",
                c.name, c.camera.width, c.camera.height
            )));
        }
        let settings = splat_render::RenderSettings {
            near,
            background: glam::Vec3::new(background.0, background.1, background.2),
            ..Default::default()
        };
        let (dir, show, renderer) = (self.dir.clone(), self.show_collision_mesh, self.renderer);
        let scene = &mut self.scene;
        let cameras: Vec<splat_render::Camera> = cams.iter().map(|c| c.camera).collect();
        let frames = py
            .detach(|| -> anyhow::Result<Vec<splat_render::Frame>> {
                if scene.is_none() {
                    *scene = Some(swarmtwin::render::Scene::of_site(&dir, show, renderer)?);
                }
                scene
                    .as_mut()
                    .expect("opened above")
                    .render(&cameras, &settings, batch)
            })
            .map_err(job_error)?;
        let n = frames.len();
        let mut rgb = Vec::with_capacity(n * (w * h * 3) as usize);
        let mut depth = Vec::with_capacity(n * (w * h) as usize);
        for f in &frames {
            rgb.extend(f.rgb8());
            depth.extend_from_slice(&f.depth);
        }
        let (n, h, w) = (n, h as usize, w as usize);
        Ok((
            PyArray1::from_vec(py, rgb).reshape([n, h, w, 3])?,
            PyArray1::from_vec(py, depth).reshape([n, h, w])?,
        ))
    }
}
