//! Triangle meshes from PLY files (`SITE_DIR/collision.ply`, written by trimesh): ascii or binary (either byte
//! order), vertex `x y z` (float or double) with any other properties skipped, faces as a `vertex_indices` (or
//! `vertex_index`) list; polygons are fanned into triangles.

use std::path::Path;

use glam::Vec3;

use crate::error::SiteMeshError;

use gaussians::PlyScalar as Scalar;

#[derive(Debug, Clone)]
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(Clone, Copy, PartialEq)]
enum Format {
    Ascii,
    Le,
    Be,
}

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    format: Format,
    words: Option<std::str::SplitAsciiWhitespace<'a>>,
}

impl Reader<'_> {
    fn value(&mut self, t: Scalar) -> Option<f64> {
        if self.format == Format::Ascii {
            return self.words.as_mut()?.next()?.parse().ok();
        }
        let n = t.size();
        let b = self.data.get(self.pos..self.pos + n)?;
        self.pos += n;
        if self.format == Format::Be {
            let mut a = [0u8; 8];
            a[..n].copy_from_slice(b);
            a[..n].reverse();
            return Some(t.read(&a));
        }
        Some(t.read(b))
    }
}

/// One element record: scalar values and list values by property index.
struct Record {
    scalars: Vec<f64>,
    lists: Vec<Vec<f64>>,
}

impl Record {
    fn new(n: usize) -> Self {
        Self {
            scalars: vec![0.0; n],
            lists: vec![Vec::new(); n],
        }
    }

    fn read(&mut self, r: &mut Reader, props: &[Property]) -> Option<()> {
        for (k, p) in props.iter().enumerate() {
            match p {
                Property::Scalar(_, t) => self.scalars[k] = r.value(*t)?,
                Property::List(_, c, t) => {
                    let n = r.value(*c)? as usize;
                    self.lists[k].clear();
                    for _ in 0..n {
                        self.lists[k].push(r.value(*t)?);
                    }
                }
            }
        }
        Some(())
    }
}

/// Vertices and triangles of a PLY mesh.
pub fn read_ply_mesh(path: &Path) -> Result<(Vec<Vec3>, Vec<[u32; 3]>), SiteMeshError> {
    read_ply(path, &[]).map(|p| (p.vertices, p.triangles))
}

/// A PLY file's vertices, the named extra vertex properties (one row per vertex, in the order asked), and its
/// triangles (none for a point set).
#[derive(Debug, Clone, Default)]
pub struct PlyVertices {
    pub vertices: Vec<Vec3>,
    pub extra: Vec<Vec<f32>>,
    pub triangles: Vec<[u32; 3]>,
}

/// The vertices of a PLY file with the vertex properties named in `extra` (each must be present).
pub fn read_ply_vertices(path: &Path, extra: &[&str]) -> Result<PlyVertices, SiteMeshError> {
    read_ply(path, extra)
}

fn read_ply(path: &Path, extra: &[&str]) -> Result<PlyVertices, SiteMeshError> {
    let data = std::fs::read(path).map_err(|source| SiteMeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |message: String| SiteMeshError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    let end = data
        .windows(11)
        .position(|w| w == b"end_header\n")
        .ok_or_else(|| bad("no `end_header` line: not a PLY file".into()))?;
    let header = std::str::from_utf8(&data[..end]).map_err(|_| bad("header is not text".into()))?;
    let mut lines = header.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err(bad("does not start with `ply`".into()));
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for line in lines {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", f, _] => {
                format = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::Le,
                    "binary_big_endian" => Format::Be,
                    other => return Err(bad(format!("unknown format {other}"))),
                })
            }
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count
                    .parse()
                    .map_err(|_| bad(format!("element count {count:?}")))?,
                props: vec![],
            }),
            ["property", "list", c, t, name] => {
                let (Some(c), Some(t)) = (Scalar::parse(c), Scalar::parse(t)) else {
                    return Err(bad(format!("property list type in {line:?}")));
                };
                elements
                    .last_mut()
                    .ok_or_else(|| bad("property before element".into()))?
                    .props
                    .push(Property::List(name.to_string(), c, t));
            }
            ["property", t, name] => {
                let t = Scalar::parse(t).ok_or_else(|| bad(format!("property type {t:?}")))?;
                elements
                    .last_mut()
                    .ok_or_else(|| bad("property before element".into()))?
                    .props
                    .push(Property::Scalar(name.to_string(), t));
            }
            _ => {}
        }
    }
    let format = format.ok_or_else(|| bad("no `format` line".into()))?;
    let body = &data[end + 11..];
    let mut r = Reader {
        data: body,
        pos: 0,
        format,
        words: None,
    };
    if format == Format::Ascii {
        r.words = Some(
            std::str::from_utf8(body)
                .map_err(|_| bad("ascii body is not text".into()))?
                .split_ascii_whitespace(),
        );
    }
    let truncated = || bad("file ends early (truncated?)".into());
    let mut vertices = Vec::new();
    let mut rows = Vec::new();
    let mut triangles = Vec::new();
    for el in &elements {
        // Guard against absurd counts before allocating.
        if format != Format::Ascii && el.count.saturating_mul(el.props.len().max(1)) > body.len() {
            return Err(truncated());
        }
        let find = |n: &str| {
            el.props.iter().position(|p| match p {
                Property::Scalar(m, _) | Property::List(m, _, _) => m == n,
            })
        };
        let mut rec = Record::new(el.props.len());
        match el.name.as_str() {
            "vertex" => {
                let (Some(ix), Some(iy), Some(iz)) = (find("x"), find("y"), find("z")) else {
                    return Err(bad("vertices need x, y and z properties".into()));
                };
                let named = extra
                    .iter()
                    .map(|n| find(n).ok_or_else(|| bad(format!("vertices have no `{n}` property"))))
                    .collect::<Result<Vec<_>, _>>()?;
                vertices.reserve(el.count);
                rows.reserve(if named.is_empty() { 0 } else { el.count });
                for _ in 0..el.count {
                    rec.read(&mut r, &el.props).ok_or_else(truncated)?;
                    let v = Vec3::new(
                        rec.scalars[ix] as f32,
                        rec.scalars[iy] as f32,
                        rec.scalars[iz] as f32,
                    );
                    if !v.is_finite() {
                        return Err(bad(format!("vertex {} is not finite", vertices.len())));
                    }
                    vertices.push(v);
                    if !named.is_empty() {
                        rows.push(named.iter().map(|&k| rec.scalars[k] as f32).collect());
                    }
                }
            }
            "face" => {
                let ii = find("vertex_indices")
                    .or_else(|| find("vertex_index"))
                    .ok_or_else(|| bad("faces need a vertex_indices list".into()))?;
                triangles.reserve(el.count);
                let nv = vertices.len() as f64;
                for f in 0..el.count {
                    rec.read(&mut r, &el.props).ok_or_else(truncated)?;
                    let ids = &rec.lists[ii];
                    if ids.len() < 3 {
                        return Err(bad(format!("face {f} has {} corners", ids.len())));
                    }
                    if let Some(b) = ids.iter().find(|&&i| i < 0.0 || i >= nv) {
                        return Err(bad(format!(
                            "face {f} refers to vertex {b}, but there are {nv} vertices"
                        )));
                    }
                    for k in 1..ids.len() - 1 {
                        triangles.push([ids[0] as u32, ids[k] as u32, ids[k + 1] as u32]);
                    }
                }
            }
            _ => {
                for _ in 0..el.count {
                    rec.read(&mut r, &el.props).ok_or_else(truncated)?;
                }
            }
        }
    }
    Ok(PlyVertices {
        vertices,
        extra: rows,
        triangles,
    })
}

/// Write a binary little-endian PLY mesh (tests and tools; the mesh stage writes its own through trimesh).
pub fn write_ply_mesh(
    path: &Path,
    vertices: &[Vec3],
    triangles: &[[u32; 3]],
) -> std::io::Result<()> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        vertices.len(),
        triangles.len()
    )
    .into_bytes();
    for v in vertices {
        for c in v.to_array() {
            out.extend(c.to_le_bytes());
        }
    }
    for t in triangles {
        out.push(3);
        for i in t {
            out.extend((*i as i32).to_le_bytes());
        }
    }
    std::fs::write(path, out)
}
