//! Reading and writing the 3DGS PLY (binary little endian or ascii; properties looked up by name).

use std::path::Path;

use glam::{Quat, Vec3};

use crate::error::PlyError;
use crate::sh;
use crate::splats::Gaussians;

/// A PLY scalar property type (also used by the site crate's mesh reader).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlyScalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl PlyScalar {
    /// The type named in a PLY header (`float`, `uchar`, `int32`, ...).
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }
    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
    /// The little-endian value at the start of `b` (at least `size()` bytes).
    pub fn read(self, b: &[u8]) -> f64 {
        match self {
            Self::I8 => b[0] as i8 as f64,
            Self::U8 => b[0] as f64,
            Self::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Self::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Self::I32 => i32::from_le_bytes(b[..4].try_into().expect("4")) as f64,
            Self::U32 => u32::from_le_bytes(b[..4].try_into().expect("4")) as f64,
            Self::F32 => f32::from_le_bytes(b[..4].try_into().expect("4")) as f64,
            Self::F64 => f64::from_le_bytes(b[..8].try_into().expect("8")),
        }
    }
}

struct Element {
    name: String,
    count: usize,
    props: Vec<(String, PlyScalar)>,
    has_list: bool,
}

/// Read a splat PLY.
pub fn read_ply(path: &Path) -> Result<Gaussians, PlyError> {
    let bytes = std::fs::read(path).map_err(|source| PlyError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_ply_bytes(path, &bytes)
}

/// Parse splat PLY bytes (`path` names the source in errors).
pub fn read_ply_bytes(path: &Path, bytes: &[u8]) -> Result<Gaussians, PlyError> {
    let p = || path.to_path_buf();
    if !bytes.starts_with(b"ply") {
        return Err(PlyError::NotPly { path: p() });
    }
    let end = find(bytes, b"end_header").ok_or(PlyError::NotPly { path: p() })?;
    let mut data_start = end + b"end_header".len();
    if bytes.get(data_start) == Some(&b'\r') {
        data_start += 1;
    }
    if bytes.get(data_start) == Some(&b'\n') {
        data_start += 1;
    }
    let header = String::from_utf8_lossy(&bytes[..end]);
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for line in header.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let mut it = line.split_whitespace();
        let bad = || PlyError::Header {
            path: p(),
            line: line.to_string(),
        };
        match it.next() {
            Some("ply") | Some("comment") | Some("obj_info") => {}
            Some("format") => format = Some(it.collect::<Vec<_>>().join(" ")),
            Some("element") => {
                let name = it.next().ok_or_else(bad)?.to_string();
                let count = it.next().and_then(|c| c.parse().ok()).ok_or_else(bad)?;
                elements.push(Element {
                    name,
                    count,
                    props: Vec::new(),
                    has_list: false,
                });
            }
            Some("property") => {
                let el = elements.last_mut().ok_or_else(bad)?;
                let ty = it.next().ok_or_else(bad)?;
                if ty == "list" {
                    el.has_list = true;
                    continue;
                }
                let ty = PlyScalar::parse(ty).ok_or_else(bad)?;
                let name = it.next().ok_or_else(bad)?.to_string();
                el.props.push((name, ty));
            }
            _ => return Err(bad()),
        }
    }
    let format = format.unwrap_or_default();
    let ascii = match format.as_str() {
        "binary_little_endian 1.0" => false,
        "ascii 1.0" => true,
        _ => return Err(PlyError::Format { path: p(), format }),
    };
    let vi = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or(PlyError::NoVertices { path: p() })?;
    let mut offset = data_start;
    let mut skip_lines = 0usize;
    for e in &elements[..vi] {
        if e.has_list {
            return Err(PlyError::Unskippable {
                path: p(),
                element: e.name.clone(),
            });
        }
        offset = offset.saturating_add(
            e.count
                .saturating_mul(e.props.iter().map(|(_, t)| t.size()).sum::<usize>()),
        );
        skip_lines = skip_lines.saturating_add(e.count);
    }
    let v = &elements[vi];
    if v.has_list {
        return Err(PlyError::Unskippable {
            path: p(),
            element: "vertex".into(),
        });
    }
    let col = |name: &str| v.props.iter().position(|(n, _)| n == name);
    let need = |name: &str| {
        col(name).ok_or_else(|| PlyError::MissingProperty {
            path: p(),
            name: name.to_string(),
        })
    };
    let pos = [need("x")?, need("y")?, need("z")?];
    let scl = [need("scale_0")?, need("scale_1")?, need("scale_2")?];
    let rot = [
        need("rot_0")?,
        need("rot_1")?,
        need("rot_2")?,
        need("rot_3")?,
    ];
    let opa = need("opacity")?;
    let dc = [need("f_dc_0")?, need("f_dc_1")?, need("f_dc_2")?];
    let n_rest = v
        .props
        .iter()
        .filter(|(n, _)| n.starts_with("f_rest_"))
        .count();
    let degree = sh::degree_from_rest_count(n_rest).ok_or(PlyError::ShCount {
        path: p(),
        count: n_rest,
    })?;
    let rest: Vec<usize> = (0..n_rest)
        .map(|i| need(&format!("f_rest_{i}")))
        .collect::<Result<_, _>>()?;

    // Decode every vertex into f64 rows (sizes are checked against the data before anything is allocated).
    let nprops = v.props.len();
    let truncated = |available: usize, needed: usize| PlyError::Truncated {
        path: p(),
        vertices: v.count,
        needed,
        available,
    };
    let mut values;
    if ascii {
        let text = String::from_utf8_lossy(&bytes[data_start..]);
        let available = text.lines().count().saturating_sub(skip_lines);
        if available < v.count {
            return Err(truncated(available, v.count));
        }
        values = vec![0.0f64; v.count * nprops];
        let mut lines = text.lines().skip(skip_lines);
        for i in 0..v.count {
            let line = lines.next().ok_or(PlyError::Truncated {
                path: p(),
                vertices: v.count,
                needed: v.count,
                available: i,
            })?;
            let fields: Vec<&str> = line.split_whitespace().collect();
            if fields.len() != nprops {
                return Err(PlyError::Ascii {
                    path: p(),
                    line: i + 1,
                    message: format!(
                        "{} values, the header declares {nprops} properties",
                        fields.len()
                    ),
                });
            }
            for (j, f) in fields.iter().enumerate() {
                values[i * nprops + j] = f.parse().map_err(|_| PlyError::Ascii {
                    path: p(),
                    line: i + 1,
                    message: format!("{f:?} is not a number"),
                })?;
            }
        }
    } else {
        let stride: usize = v.props.iter().map(|(_, t)| t.size()).sum();
        let needed = v
            .count
            .checked_mul(stride)
            .and_then(|n| n.checked_add(offset))
            .unwrap_or(usize::MAX);
        if bytes.len() < needed {
            return Err(truncated(
                bytes.len().saturating_sub(data_start),
                needed.saturating_sub(data_start),
            ));
        }
        values = vec![0.0f64; v.count * nprops];
        for i in 0..v.count {
            let mut o = offset + i * stride;
            for (j, (_, t)) in v.props.iter().enumerate() {
                values[i * nprops + j] = t.read(&bytes[o..]);
                o += t.size();
            }
        }
    }

    let mut g = Gaussians::with_degree(degree);
    let k = sh::num_coeffs(degree);
    let mut coeffs = vec![[0.0f32; 3]; k];
    for i in 0..v.count {
        let row = &values[i * nprops..(i + 1) * nprops];
        let get = |c: usize| -> Result<f32, PlyError> {
            let x = row[c];
            if !x.is_finite() {
                return Err(PlyError::NonFinite {
                    path: p(),
                    index: i,
                    property: v.props[c].0.clone(),
                    value: x,
                });
            }
            Ok(x as f32)
        };
        let mean = Vec3::new(get(pos[0])?, get(pos[1])?, get(pos[2])?);
        let log_scale = Vec3::new(get(scl[0])?, get(scl[1])?, get(scl[2])?);
        // rot_0 is w.
        let rotation = Quat::from_xyzw(get(rot[1])?, get(rot[2])?, get(rot[3])?, get(rot[0])?);
        coeffs[0] = [get(dc[0])?, get(dc[1])?, get(dc[2])?];
        // Channel-major: f_rest_{c (K−1) + (k−1)}.
        for kk in 1..k {
            for (c, slot) in coeffs[kk].iter_mut().enumerate() {
                *slot = get(rest[c * (k - 1) + (kk - 1)])?;
            }
        }
        g.push(mean, log_scale, rotation, get(opa)?, &coeffs);
    }
    Ok(g)
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Encode in the INRIA layout (x y z nx ny nz f_dc_* f_rest_* opacity scale_* rot_*), binary little endian.
/// `comments` are written as header comments (e.g. the frame).
pub fn write_ply_bytes(g: &Gaussians, comments: &[&str]) -> Vec<u8> {
    let k = g.coeffs_per_splat();
    let mut names: Vec<String> = [
        "x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    names.extend((0..3 * (k - 1)).map(|i| format!("f_rest_{i}")));
    names.extend(
        [
            "opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3",
        ]
        .map(String::from),
    );
    let mut out = String::from("ply\nformat binary_little_endian 1.0\n");
    for c in comments {
        out.push_str(&format!("comment {c}\n"));
    }
    out.push_str(&format!(
        "comment SH degree {}\nelement vertex {}\n",
        g.sh_degree,
        g.len()
    ));
    for n in &names {
        out.push_str(&format!("property float {n}\n"));
    }
    out.push_str("end_header\n");
    let mut b = out.into_bytes();
    b.reserve(g.len() * names.len() * 4);
    for i in 0..g.len() {
        let mut push = |x: f32| b.extend(x.to_le_bytes());
        let (m, s, q) = (g.means[i], g.log_scales[i], g.rotations[i]);
        for x in [m.x, m.y, m.z, 0.0, 0.0, 0.0] {
            push(x);
        }
        let c = g.sh_of(i);
        for x in c[0] {
            push(x);
        }
        for ch in 0..3 {
            for coeff in c.iter().skip(1) {
                push(coeff[ch]);
            }
        }
        push(g.opacity_logits[i]);
        for x in [s.x, s.y, s.z, q.w, q.x, q.y, q.z] {
            push(x);
        }
    }
    b
}

/// Write atomically (temporary file + rename).
pub fn write_ply(path: &Path, g: &Gaussians, comments: &[&str]) -> Result<(), PlyError> {
    let tmp = path.with_file_name(format!(
        ".tmp-{}",
        path.file_name()
            .and_then(|s| s.to_str())
            .unwrap_or("splats.ply")
    ));
    let io = |source| PlyError::Io {
        path: path.to_path_buf(),
        source,
    };
    std::fs::write(&tmp, write_ply_bytes(g, comments)).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}
