//! Resumable checkpoints: one file, a JSON header line (step, sizes, strategy state, config) then the raw
//! little-endian f32 arrays of the parameters and the Adam moments. Written atomically (temporary file + rename).

use std::io::{BufRead, Read, Write};
use std::path::Path;

use gaussians::Gaussians;
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::appearance::Appearance;
use crate::config::TrainConfig;
use crate::error::TrainError;
use crate::model::{AdamState, Model};

#[derive(Debug, Serialize, Deserialize)]
struct Header {
    format: String,
    step: u32,
    splats: usize,
    sh_degree: u32,
    strategy: String,
    strategy_state: serde_json::Value,
    /// Per-view appearance transforms and their moments (absent in checkpoints written before them).
    #[serde(default)]
    appearance: Option<Appearance>,
    config: TrainConfig,
}

const FORMAT: &str = "swarmtwin-train-checkpoint-1";

pub struct Checkpoint {
    pub step: u32,
    pub model: Model,
    pub strategy: String,
    pub strategy_state: serde_json::Value,
    pub appearance: Option<Appearance>,
    pub config: TrainConfig,
}

fn arrays(model: &Model) -> Vec<Vec<f32>> {
    let g = &model.splats;
    let mut out = vec![
        g.means.iter().flat_map(|v| v.to_array()).collect(),
        g.log_scales.iter().flat_map(|v| v.to_array()).collect(),
        g.rotations
            .iter()
            .flat_map(|q| [q.w, q.x, q.y, q.z])
            .collect(),
        g.opacity_logits.clone(),
        g.sh.iter().flatten().copied().collect(),
    ];
    for a in &model.adam {
        out.push(a.m.clone());
        out.push(a.v.clone());
    }
    out
}

pub fn save(
    path: &Path,
    step: u32,
    model: &Model,
    strategy: &str,
    strategy_state: serde_json::Value,
    appearance: Option<&Appearance>,
    config: &TrainConfig,
) -> Result<(), TrainError> {
    let header = Header {
        format: FORMAT.into(),
        step,
        splats: model.len(),
        sh_degree: model.splats.sh_degree,
        strategy: strategy.into(),
        strategy_state,
        appearance: appearance.cloned(),
        config: config.clone(),
    };
    let tmp = path.with_extension("tmp");
    let io = |e| TrainError::io(path, e);
    {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp).map_err(io)?);
        serde_json::to_writer(&mut f, &header).map_err(|e| TrainError::io(path, e.into()))?;
        f.write_all(b"\n").map_err(io)?;
        for a in arrays(model) {
            f.write_all(bytemuck::cast_slice(&a)).map_err(io)?;
        }
        f.flush().map_err(io)?;
    }
    std::fs::rename(&tmp, path).map_err(io)
}

pub fn load(path: &Path) -> Result<Checkpoint, TrainError> {
    let bad = |detail: String| TrainError::Checkpoint {
        path: path.to_path_buf(),
        detail,
    };
    let f = std::fs::File::open(path).map_err(|e| TrainError::io(path, e))?;
    let mut r = std::io::BufReader::new(f);
    let mut line = String::new();
    r.read_line(&mut line)
        .map_err(|e| TrainError::io(path, e))?;
    let h: Header =
        serde_json::from_str(&line).map_err(|e| bad(format!("unreadable header ({e})")))?;
    if h.format != FORMAT {
        return Err(bad(format!("format {:?}, expected {FORMAT:?}", h.format)));
    }
    let n = h.splats;
    let k = gaussians::sh::num_coeffs(h.sh_degree);
    let mut read = |count: usize| -> Result<Vec<f32>, TrainError> {
        let mut bytes = vec![0u8; count * 4];
        r.read_exact(&mut bytes)
            .map_err(|_| bad("truncated; delete it to start again".into()))?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    };
    let means = read(3 * n)?;
    let scales = read(3 * n)?;
    let quats = read(4 * n)?;
    let opac = read(n)?;
    let sh = read(3 * k * n)?;
    let mut g = Gaussians::with_degree(h.sh_degree);
    g.means = means
        .chunks(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    g.log_scales = scales
        .chunks(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    g.rotations = quats
        .chunks(4)
        .map(|c| Quat::from_xyzw(c[1], c[2], c[3], c[0]))
        .collect();
    g.opacity_logits = opac;
    g.sh = sh.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let strides = [3, 3, 4, 1, 3, 3 * (k - 1)];
    let mut adam: [AdamState; 6] = Default::default();
    for (a, s) in adam.iter_mut().zip(strides) {
        a.stride = s;
        a.m = read(s * n)?;
        a.v = read(s * n)?;
    }
    Ok(Checkpoint {
        step: h.step,
        model: Model { splats: g, adam },
        strategy: h.strategy,
        strategy_state: h.strategy_state,
        appearance: h.appearance,
        config: h.config,
    })
}
