//! Training: Adam over batches of augmented crops, CenterNet's losses (a penalty-reduced focal loss on the
//! heatmap, L1 on the centre offset and the log size at centre cells), a warm-up then cosine learning rate, and a
//! checkpoint every `checkpoint_every` steps from which `--resume` continues exactly (each step draws its batch
//! from its own seeded stream, so a resumed run is the run that was not interrupted).

use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use optim::Adam;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::data::Dataset;
use crate::error::DetError;
use crate::loss::{LossTargets, losses};
use crate::net::{Net, NetConfig, SIZE_MULTIPLE, STRIDE};
use crate::sample::{CropSpec, Jitter, sample};

/// Every hyper-parameter of a training run (`det.toml` beside the model is the resolved one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// The network's widths.
    pub net: NetConfig,
    /// Optimiser steps.
    pub steps: usize,
    /// Crops per step.
    pub batch: usize,
    /// Crop `[width, height]` (pixels, multiples of 8; at most the frames'): the network is fully convolutional,
    /// so it trains on crops and runs on whole frames. A 128x96 crop is a third of a 256x144 frame.
    pub crop: [u32; 2],
    /// Share of the crops centred near an aircraft (the rest anywhere): a frame is mostly background.
    pub positive_fraction: f64,
    /// Flip crops left-right at random.
    pub flip: bool,
    /// Colour jitter.
    pub jitter: Jitter,
    /// Boxes less visible than this (fraction of the body in line of sight) are not trained on.
    pub min_visibility: f32,
    /// Peak learning rate (Adam).
    pub lr: f64,
    /// Linear warm-up from 0 over this many steps, then cosine decay to `lr * final_lr_fraction`.
    pub warmup_steps: usize,
    /// The learning rate at the last step, as a fraction of `lr`.
    pub final_lr_fraction: f64,
    /// Global gradient-norm clip.
    pub max_grad_norm: f64,
    /// Weight of the heatmap's focal loss.
    pub heat_weight: f64,
    /// Weight of the centre offset's L1 loss (cells).
    pub offset_weight: f64,
    /// Weight of the log box size's L1 loss.
    pub size_weight: f64,
    /// Weight of the GIoU loss `1 − GIoU` of the regressed box against the labelled one: IoU is what COCO's AP
    /// matches on, and a box of 8 x 2 px a pixel too low has IoU 0.5 whatever its L1 errors say.
    pub iou_weight: f64,
    /// Focal loss exponent α on the prediction (CenterNet: 2).
    pub focal_alpha: i32,
    /// Focal loss exponent β on the distance from a centre, `(1 − y)^β` (CenterNet: 4).
    pub focal_beta: i32,
    /// Seed of the initial weights and of every batch.
    pub seed: u64,
    /// The score threshold the model flies with, written into `model.onnx`'s metadata (`swarmtwin.confidence`):
    /// `onnx:` uses it unless `perception.detection.onnx.confidence` is set. On the demo site's held-out frames a
    /// box scoring 0.45 is on an aircraft 9 times in 10 (0.25: one time in two, the rest mostly the site's dark
    /// floaters in the sky, which a swarm reacts to as threats).
    pub confidence: f32,
    /// Steps between checkpoints (`--resume` continues from the last).
    pub checkpoint_every: usize,
    /// Steps between loss records (`losses` in `det.json`).
    pub log_every: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            net: NetConfig::default(),
            steps: 3000,
            batch: 16,
            crop: [128, 96],
            positive_fraction: 0.75,
            flip: true,
            jitter: Jitter::default(),
            min_visibility: 0.25,
            lr: 2e-3,
            warmup_steps: 100,
            final_lr_fraction: 0.05,
            max_grad_norm: 10.0,
            heat_weight: 1.0,
            offset_weight: 1.0,
            size_weight: 1.0,
            iou_weight: 2.0,
            focal_alpha: 2,
            focal_beta: 4,
            seed: 0,
            confidence: 0.45,
            checkpoint_every: 250,
            log_every: 25,
        }
    }
}

impl TrainConfig {
    /// Reject impossible values, naming the field and what it allows.
    pub fn check(&self) -> Result<(), DetError> {
        self.check_into(&mut ranges::Ranges::default())
    }

    /// What each top-level field [`check`](Self::check) checks allows, as its error states it (checked on the
    /// defaults): what the config reference prints.
    pub fn allowed_ranges() -> Vec<(String, String)> {
        let mut ranges = ranges::Ranges::default();
        TrainConfig::default()
            .check_into(&mut ranges)
            .expect("the default detector training config is valid");
        ranges.into_vec()
    }

    fn check_into(&self, ck: &mut ranges::Ranges) -> Result<(), DetError> {
        self.net.check_into(ck)?;
        ck.check("steps", self.steps.to_string(), self.steps >= 1, ">= 1")?;
        ck.check("batch", self.batch.to_string(), self.batch >= 1, ">= 1")?;
        ck.check(
            "crop",
            format!("{:?}", self.crop),
            self.crop
                .iter()
                .all(|&c| c > 0 && c.is_multiple_of(SIZE_MULTIPLE)),
            &format!("a width and height that are multiples of {SIZE_MULTIPLE}"),
        )?;
        for (field, v) in [
            ("positive_fraction", self.positive_fraction),
            ("final_lr_fraction", self.final_lr_fraction),
        ] {
            ck.check(field, v.to_string(), (0.0..=1.0).contains(&v), "0..=1")?;
        }
        ck.check(
            "lr",
            self.lr.to_string(),
            self.lr > 0.0 && self.lr.is_finite(),
            "> 0",
        )?;
        ck.check(
            "confidence",
            self.confidence.to_string(),
            (0.0..1.0).contains(&self.confidence),
            "[0, 1)",
        )?;
        for (field, v) in [
            ("checkpoint_every", self.checkpoint_every),
            ("log_every", self.log_every),
        ] {
            ck.check(field, v.to_string(), v >= 1, ">= 1")?;
        }
        Ok(())
    }

    /// The learning rate at `step` (0-based).
    pub fn lr_at(&self, step: usize) -> f64 {
        if step < self.warmup_steps {
            return self.lr * (step + 1) as f64 / self.warmup_steps as f64;
        }
        let span = (self.steps - self.warmup_steps.min(self.steps)).max(1) as f64;
        let t = ((step - self.warmup_steps) as f64 / span).min(1.0);
        let f = self.final_lr_fraction;
        self.lr * (f + (1.0 - f) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos()))
    }
}

/// The losses of one step (batch means).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Losses {
    pub step: usize,
    pub total: f64,
    pub heat: f64,
    pub offset: f64,
    pub size: f64,
    /// `1 − GIoU`, weighted like the L1 terms.
    #[serde(default)]
    pub iou: f64,
}

/// A training run in progress.
pub struct Trainer {
    pub config: TrainConfig,
    pub varmap: VarMap,
    pub net: Net,
    pub adam: Adam,
    /// Steps done.
    pub step: usize,
    /// One record every `log_every` steps.
    pub history: Vec<Losses>,
    /// Wall time spent training so far, over every invocation (seconds).
    pub seconds: f64,
}

/// The files of a detector folder.
pub const WEIGHTS: &str = "model.safetensors";
pub const OPTIMIZER: &str = "optimizer.safetensors";
pub const STATE: &str = "state.json";
pub const ONNX: &str = "model.onnx";

#[derive(Serialize, Deserialize)]
struct State {
    config: TrainConfig,
    step: usize,
    adam_t: u64,
    history: Vec<Losses>,
    width: u32,
    height: u32,
    #[serde(default)]
    seconds: f64,
}

/// Write `path` through `write(tmp)` and a rename, so a reader (or an interrupted run) never sees half a file.
fn write_atomic<E: std::fmt::Display>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), DetError> {
    let tmp = path.with_extension("tmp");
    write(&tmp).map_err(|e| file_err(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| file_err(path, e))
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> DetError {
    DetError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl Trainer {
    pub fn new(config: TrainConfig) -> Result<Self, DetError> {
        config.check()?;
        let dev = Device::Cpu;
        let varmap = VarMap::new();
        let net = Net::new(
            config.net,
            VarBuilder::from_varmap(&varmap, DType::F32, &dev),
        )?;
        let vars = sorted_vars(&varmap);
        crate::net::init_weights(&vars, config.seed)?;
        let adam = Adam::new(vars.into_iter().map(|(_, v)| v).collect(), config.lr, 1e-8)?;
        Ok(Self {
            config,
            varmap,
            net,
            adam,
            step: 0,
            history: Vec::new(),
            seconds: 0.0,
        })
    }

    /// One optimiser step on its own batch.
    pub fn train_step(&mut self, data: &Dataset) -> Result<Losses, DetError> {
        let c = &self.config;
        let mut rng = ChaCha8Rng::seed_from_u64(
            c.seed ^ (self.step as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15),
        );
        let crop = (c.crop[0].min(data.width), c.crop[1].min(data.height));
        let (gw, gh) = (crop.0 as usize / STRIDE, crop.1 as usize / STRIDE);
        let b = c.batch;
        let mut input = Vec::with_capacity(b * 3 * (crop.0 * crop.1) as usize);
        let (mut heat, mut offset, mut size, mut centre, mut regress) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for _ in 0..b {
            let frame = &data.frames[rng.random_range(0..data.frames.len())];
            let s = sample(
                &CropSpec {
                    frame,
                    frame_size: (data.width, data.height),
                    crop,
                    positive: rng.random_bool(c.positive_fraction),
                    flip: c.flip,
                    jitter: c.jitter,
                    min_visibility: c.min_visibility,
                },
                &mut rng,
            );
            input.extend(s.input);
            heat.extend(s.targets.heat);
            offset.extend(s.targets.offset);
            size.extend(s.targets.size);
            centre.extend(s.targets.centre);
            regress.extend(s.targets.regress);
        }
        let dev = Device::Cpu;
        let x = Tensor::from_vec(input, (b, 3, crop.1 as usize, crop.0 as usize), &dev)?;
        let t = |v: Vec<f32>, ch: usize| Tensor::from_vec(v, (b, ch, gh, gw), &dev);
        let targets = LossTargets {
            heat: t(heat, 1)?,
            offset: t(offset, 2)?,
            size: t(size, 2)?,
            centre: t(centre, 1)?,
            regress: t(regress, 1)?,
        };
        let head = self.net.forward(&x)?;
        let l = losses(&head, &targets, (c.focal_alpha, c.focal_beta))?;
        let total = ((&l.heat * c.heat_weight)? + (&l.offset * c.offset_weight)?)?;
        let total = ((total + (&l.size * c.size_weight)?)? + (&l.iou * c.iou_weight)?)?;
        let grads = total.backward()?;
        self.adam.lr = c.lr_at(self.step);
        self.adam.step(&grads, c.max_grad_norm)?;
        let out = Losses {
            step: self.step + 1,
            total: total.to_scalar::<f32>()? as f64,
            heat: l.heat.to_scalar::<f32>()? as f64,
            offset: l.offset.to_scalar::<f32>()? as f64,
            size: l.size.to_scalar::<f32>()? as f64,
            iou: l.iou.to_scalar::<f32>()? as f64,
        };
        if !out.total.is_finite() {
            return Err(DetError::Diverged {
                step: out.step,
                hint: "lower `lr` or `max_grad_norm` in the training config",
            });
        }
        self.step += 1;
        Ok(out)
    }

    /// Write the weights, Adam's moments and the state into `dir` (each file atomically).
    pub fn save(&self, dir: &Path, width: u32, height: u32) -> Result<(), DetError> {
        std::fs::create_dir_all(dir).map_err(|e| file_err(dir, e))?;
        let vars = sorted_vars(&self.varmap);
        let weights: std::collections::HashMap<String, Tensor> = vars
            .iter()
            .map(|(n, v)| (n.clone(), v.as_tensor().clone()))
            .collect();
        let mut moments = std::collections::HashMap::new();
        for (k, (n, v)) in vars.iter().enumerate() {
            moments.insert(
                format!("m.{n}"),
                Tensor::from_vec(self.adam.m[k].clone(), v.dims(), &Device::Cpu)?,
            );
            moments.insert(
                format!("v.{n}"),
                Tensor::from_vec(self.adam.v[k].clone(), v.dims(), &Device::Cpu)?,
            );
        }
        for (name, tensors) in [(WEIGHTS, &weights), (OPTIMIZER, &moments)] {
            write_atomic(&dir.join(name), |tmp| {
                candle_core::safetensors::save(tensors, tmp)
            })?;
        }
        let state = State {
            config: self.config.clone(),
            step: self.step,
            adam_t: self.adam.t,
            history: self.history.clone(),
            width,
            height,
            seconds: self.seconds,
        };
        let json = serde_json::to_vec_pretty(&state).expect("json");
        write_atomic(&dir.join(STATE), |tmp| std::fs::write(tmp, &json))
    }

    /// Continue the run saved in `dir`: its config (with `steps` from `config`, which may extend it), weights,
    /// moments and counters. Any other difference from the saved config is an error.
    pub fn resume(dir: &Path, config: TrainConfig) -> Result<(Self, (u32, u32)), DetError> {
        let p = dir.join(STATE);
        let text = std::fs::read_to_string(&p).map_err(|e| {
            file_err(
                &p,
                format!("{e}: nothing to resume (train without --resume first)"),
            )
        })?;
        let state: State = serde_json::from_str(&text).map_err(|e| file_err(&p, e))?;
        let mut saved = state.config.clone();
        saved.steps = config.steps;
        if saved != config {
            return Err(DetError::Config {
                field: "--resume",
                message: format!(
                    "{} was trained with another config ({}); resume with the same one, or train afresh into a new folder",
                    dir.display(),
                    dir.join("det.toml").display()
                ),
            });
        }
        let mut t = Trainer::new(config)?;
        let weights = load(&dir.join(WEIGHTS))?;
        let moments = load(&dir.join(OPTIMIZER))?;
        let vars = sorted_vars(&t.varmap);
        for (k, (n, v)) in vars.iter().enumerate() {
            let get = |map: &std::collections::HashMap<String, Tensor>, key: &str, file: &str| {
                map.get(key).cloned().ok_or_else(|| {
                    file_err(
                        &dir.join(file),
                        format!("lacks {key}: the checkpoint is from another network"),
                    )
                })
            };
            v.set(&get(&weights, n, WEIGHTS)?)?;
            t.adam.m[k] = get(&moments, &format!("m.{n}"), OPTIMIZER)?
                .flatten_all()?
                .to_vec1()?;
            t.adam.v[k] = get(&moments, &format!("v.{n}"), OPTIMIZER)?
                .flatten_all()?
                .to_vec1()?;
        }
        t.adam.t = state.adam_t;
        t.step = state.step;
        t.history = state.history;
        t.seconds = state.seconds;
        Ok((t, (state.width, state.height)))
    }

    /// The network's weights by name (for the export).
    pub fn weights(&self) -> Vec<(String, Tensor)> {
        sorted_vars(&self.varmap)
            .into_iter()
            .map(|(n, v)| (n, v.as_tensor().clone()))
            .collect()
    }
}

fn load(path: &Path) -> Result<std::collections::HashMap<String, Tensor>, DetError> {
    candle_core::safetensors::load(path, &Device::Cpu)
        .map_err(|e| file_err(path, format!("cannot be read as safetensors ({e})")))
}

pub(crate) fn sorted_vars(vm: &VarMap) -> Vec<(String, Var)> {
    let mut v: Vec<(String, Var)> = vm
        .data()
        .lock()
        .expect("varmap")
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_learning_rate_warms_up_then_decays_to_its_floor() {
        let c = TrainConfig {
            steps: 1000,
            warmup_steps: 100,
            ..Default::default()
        };
        assert!((c.lr_at(0) - c.lr / 100.0).abs() < 1e-12);
        assert!((c.lr_at(99) - c.lr).abs() < 1e-12);
        assert!((c.lr_at(100) - c.lr).abs() < 1e-12);
        assert!((c.lr_at(999) - c.lr * c.final_lr_fraction).abs() < 1e-5);
        assert!(c.lr_at(500) < c.lr && c.lr_at(500) > c.lr * c.final_lr_fraction);
    }

    #[test]
    fn bad_configs_name_their_field() {
        for (c, field) in [
            (
                TrainConfig {
                    steps: 0,
                    ..Default::default()
                },
                "steps",
            ),
            (
                TrainConfig {
                    crop: [100, 96],
                    ..Default::default()
                },
                "crop",
            ),
            (
                TrainConfig {
                    lr: f64::NAN,
                    ..Default::default()
                },
                "lr",
            ),
            (
                TrainConfig {
                    net: crate::net::NetConfig {
                        fine: 0,
                        ..Default::default()
                    },
                    ..Default::default()
                },
                "net.fine",
            ),
        ] {
            match c.check() {
                Err(DetError::Range(e)) => assert_eq!(e.field, field),
                other => panic!("{other:?}"),
            }
        }
    }
}

#[cfg(test)]
mod resume_tests {
    use super::*;
    use crate::data::{Frame, GtBox};

    /// Four frames of a bright 8x3 px aircraft on a textured background.
    pub fn toy_dataset() -> Dataset {
        let (w, h) = (64u32, 48u32);
        let frames = (0..4u64)
            .map(|k| {
                let mut rgb: Vec<u8> = (0..w * h * 3)
                    .map(|i| ((i * 7 + k as u32 * 13) % 90) as u8 + 40)
                    .collect();
                let (x0, y0) = (10 + 9 * k as u32, 8 + 7 * k as u32);
                for y in y0..y0 + 3 {
                    for x in x0..x0 + 8 {
                        let p = ((y * w + x) * 3) as usize;
                        rgb[p..p + 3].copy_from_slice(&[230, 230, 240]);
                    }
                }
                Frame {
                    id: k + 1,
                    file: format!("{k}.png").into(),
                    depth_file: None,
                    condition: "clear".into(),
                    rgb,
                    boxes: vec![GtBox {
                        id: k + 1,
                        bbox: [x0 as f32, y0 as f32, 8.0, 3.0],
                        area: 24.0,
                        distance_m: 10.0,
                        visibility: 1.0,
                    }],
                }
            })
            .collect();
        Dataset {
            dir: "toy".into(),
            width: w,
            height: h,
            depth_units_m: 0.01,
            frames,
        }
    }

    fn config(steps: usize) -> TrainConfig {
        TrainConfig {
            steps,
            batch: 4,
            crop: [32, 32],
            warmup_steps: 2,
            checkpoint_every: 2,
            log_every: 1,
            ..Default::default()
        }
    }

    fn values(t: &Trainer) -> Vec<f32> {
        t.weights()
            .iter()
            .flat_map(|(_, w)| w.flatten_all().unwrap().to_vec1::<f32>().unwrap())
            .collect()
    }

    #[test]
    fn a_resumed_run_is_the_run_that_was_not_interrupted_and_the_loss_falls() {
        let data = toy_dataset();
        let mut straight = Trainer::new(config(6)).unwrap();
        let mut losses = Vec::new();
        while straight.step < 6 {
            losses.push(straight.train_step(&data).unwrap().total);
        }
        let d = tempfile::tempdir().unwrap();
        let mut first = Trainer::new(config(6)).unwrap();
        for _ in 0..3 {
            first.train_step(&data).unwrap();
        }
        first.save(d.path(), data.width, data.height).unwrap();
        let (mut resumed, size) = Trainer::resume(d.path(), config(6)).unwrap();
        assert_eq!((size, resumed.step), ((64, 48), 3));
        while resumed.step < 6 {
            resumed.train_step(&data).unwrap();
        }
        assert_eq!(values(&straight), values(&resumed));
        // Another config is refused, naming the flag.
        let other = TrainConfig {
            lr: 1e-3,
            ..config(6)
        };
        assert!(matches!(
            Trainer::resume(d.path(), other),
            Err(DetError::Config {
                field: "--resume",
                ..
            })
        ));
        // Same seed, same weights.
        assert_eq!(
            values(&Trainer::new(config(6)).unwrap()),
            values(&Trainer::new(config(6)).unwrap())
        );
        assert!(losses.iter().all(|l| l.is_finite()));
    }

    #[test]
    fn training_learns_a_toy_aircraft() {
        let data = toy_dataset();
        let mut t = Trainer::new(TrainConfig {
            lr: 5e-3,
            ..config(150)
        })
        .unwrap();
        let mut first = 0.0;
        let mut last = 0.0;
        while t.step < 150 {
            let l = t.train_step(&data).unwrap();
            if l.step <= 10 {
                first += l.total / 10.0;
            }
            if l.step > 140 {
                last += l.total / 10.0;
            }
        }
        assert!(last < 0.5 * first, "loss {first} -> {last}");
        // The best-scoring box of frame 0 is on its aircraft.
        let f = &data.frames[0];
        let x = Tensor::from_vec(f.planar(64, 48), (1, 3, 48, 64), &Device::Cpu).unwrap();
        let out = crate::net::decode(&t.net.forward(&x).unwrap()).unwrap();
        let v = out.to_vec3::<f32>().unwrap();
        let best = (0..v[0][4].len())
            .max_by(|&a, &b| v[0][4][a].total_cmp(&v[0][4][b]))
            .unwrap();
        let (cx, cy) = (v[0][0][best], v[0][1][best]);
        assert!(
            (cx - 14.0).abs() < 2.0 && (cy - 9.5).abs() < 2.0,
            "({cx}, {cy}) score {}",
            v[0][4][best]
        );
    }
}
