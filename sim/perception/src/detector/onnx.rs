//! The `onnx:PATH` detector: a user's YOLO-style model run on every frame with tract (pure-Rust ONNX inference).
//! Input and output layouts, normalisation and decoding are [`OnnxConfig`]'s; the model is specialised to a
//! concrete input size and batch once (one plan per batch size). Boxes scoring at least `confidence` go through
//! per-class non-maximum suppression and come back in frame pixels.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use swarm::perception::{OnnxConfig, OnnxLayout};
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid as _;

use super::boxes::{PixelBox, blobs_of_boxes, nms};
use super::{Blob, Detector, DetectorError, FrameInput};

/// The model property holding the frame size (`WxH`) a model was trained for: its ONNX metadata entry
/// `swarmtwin.frame_size`.
pub const FRAME_SIZE_PROPERTY: &str = "onnx.metadata_props.swarmtwin.frame_size";

/// The model property holding the score threshold a model was tuned to fly with: ONNX metadata
/// `swarmtwin.confidence`.
pub const CONFIDENCE_PROPERTY: &str = "onnx.metadata_props.swarmtwin.confidence";

/// The most boxes one frame keeps after NMS.
pub const MAX_BOXES: usize = 300;

type Plan = std::sync::Arc<TypedSimplePlan>;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum InputLayout {
    Nchw,
    Nhwc,
}

/// A decoded layout: `auto` is resolved against the model's output shape at load.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OutputLayout {
    /// `[N, 4 + classes, boxes]`.
    YoloV8,
    /// `[N, boxes, 5 + classes]` (objectness at index 4).
    YoloV5,
}

pub struct OnnxDetector {
    path: PathBuf,
    cfg: OnnxConfig,
    model: InferenceModel,
    input: InputLayout,
    /// Model input size (width, height).
    size: (usize, usize),
    /// The model's own batch size when it fixes one.
    fixed_batch: Option<usize>,
    output: OutputLayout,
    /// The score threshold in force: the config's, else the model's own, else the default.
    confidence: f32,
    plans: BTreeMap<usize, Plan>,
}

fn shape_text(dims: &[Option<usize>]) -> String {
    let d: Vec<String> = dims
        .iter()
        .map(|d| d.map_or("?".into(), |v| v.to_string()))
        .collect();
    format!("[{}]", d.join(", "))
}

impl OnnxDetector {
    /// Load and check a model: one input of rank 4 with 3 channels first or last, one output the decoder can read
    /// (checked by running a blank input once). An input size the model leaves open comes from
    /// `cfg.input_size`, else from `frame` (width, height).
    pub fn load_for(
        path: &Path,
        cfg: &OnnxConfig,
        frame: Option<(u32, u32)>,
    ) -> Result<Self, DetectorError> {
        let err = |message: String| DetectorError::Model {
            path: path.to_path_buf(),
            message,
        };
        if !path.is_file() {
            return Err(err(
                "no such file: give onnx:PATH to an exported model (e.g. `yolo export format=onnx`)".into(),
            ));
        }
        let model = tract_onnx::onnx()
            .model_for_path(path)
            .map_err(|e| err(format!("does not load as ONNX: {e:#}")))?;
        let property = |key: &str| -> Option<String> {
            model.properties.get(key).and_then(|t| {
                t.to_plain_array_view::<String>()
                    .ok()?
                    .iter()
                    .next()
                    .cloned()
            })
        };
        let own_confidence = match property(CONFIDENCE_PROPERTY) {
            None => None,
            Some(text) => match text.parse::<f32>() {
                Ok(c) if (0.0..1.0).contains(&c) => Some(c),
                _ => {
                    return Err(err(format!(
                        "its metadata swarmtwin.confidence = {text:?} is not a score in 0..1: re-export it, or set \
                         perception.detection.onnx.confidence"
                    )));
                }
            },
        };
        let confidence = cfg
            .confidence
            .or(own_confidence)
            .unwrap_or(OnnxConfig::DEFAULT_CONFIDENCE);
        // A model that records the frame size it was trained for (`swarmtwin train-detector` does) runs on that
        // size only: letterboxed into it, its tiny boxes would be other sizes than it learned.
        if let (Some(trained), Some((fw, fh))) = (property(FRAME_SIZE_PROPERTY), frame)
            && trained != format!("{fw}x{fh}")
        {
            return Err(err(format!(
                "was trained for {trained} frames but the cameras are {fw}x{fh}: fly it with --camera-size \
                 {trained}, or train one at {fw}x{fh} (`swarmtwin dataset SITE -o DATA --size {fw}x{fh}`, then \
                 `swarmtwin train-detector DATA -o DIR`)"
            )));
        }
        if model.inputs.len() != 1 {
            return Err(err(format!(
                "has {} inputs; expected one image input [N, 3, H, W] or [N, H, W, 3]",
                model.inputs.len()
            )));
        }
        let fact = model
            .input_fact(0)
            .map_err(|e| err(format!("its input: {e}")))?;
        let dims: Vec<Option<usize>> = fact
            .shape
            .dims()
            .map(|d| {
                d.concretize()
                    .and_then(|d| d.as_i64())
                    .and_then(|d| usize::try_from(d).ok())
            })
            .collect();
        let expected = "expected [N, 3, H, W] or [N, H, W, 3] (RGB)";
        if fact.shape.is_open() || dims.len() != 4 {
            return Err(err(format!(
                "input has shape {} (rank {}); {expected}",
                shape_text(&dims),
                if fact.shape.is_open() {
                    "unknown".into()
                } else {
                    dims.len().to_string()
                }
            )));
        }
        let input = match (dims[1], dims[3]) {
            (Some(3), _) => InputLayout::Nchw,
            (_, Some(3)) => InputLayout::Nhwc,
            (None, _) => InputLayout::Nchw,
            _ => {
                return Err(err(format!(
                    "input has shape {}: no axis of 3 colour channels; {expected}",
                    shape_text(&dims)
                )));
            }
        };
        let (hw_axes, _) = match input {
            InputLayout::Nchw => ((2, 3), 1),
            InputLayout::Nhwc => ((1, 2), 3),
        };
        let from_cfg = |k: usize| (cfg.input_size[k] > 0).then_some(cfg.input_size[k] as usize);
        let from_frame = |k: usize| frame.map(|f| if k == 0 { f.0 as usize } else { f.1 as usize });
        let w = dims[hw_axes.1].or(from_cfg(0)).or(from_frame(0));
        let h = dims[hw_axes.0].or(from_cfg(1)).or(from_frame(1));
        let (Some(w), Some(h)) = (w, h) else {
            return Err(err(format!(
                "input has shape {} with an open height or width: set perception.detection.onnx.input_size = [W, H]",
                shape_text(&dims)
            )));
        };
        let layout = match cfg.layout {
            OnnxLayout::Yolov8 => Some(OutputLayout::YoloV8),
            OnnxLayout::Yolov5 => Some(OutputLayout::YoloV5),
            OnnxLayout::Auto => None,
        };
        let mut me = Self {
            path: path.to_path_buf(),
            cfg: cfg.clone(),
            model,
            input,
            size: (w, h),
            fixed_batch: dims[0],
            output: layout.unwrap_or(OutputLayout::YoloV8),
            confidence,
            plans: BTreeMap::new(),
        };
        // One blank batch through the model: the output's shape decides (or checks) the layout now, not mid-run.
        let b = me.fixed_batch.unwrap_or(1);
        let out = me.run_batch(&vec![0.0; b * 3 * w * h], b)?;
        let shape = out.shape().to_vec();
        me.output = me.check_output(&shape, layout)?;
        Ok(me)
    }

    fn model_error(&self, message: String) -> DetectorError {
        DetectorError::Model {
            path: self.path.clone(),
            message,
        }
    }

    /// The output layout for an output of `shape`, or why the decoder cannot read it.
    fn check_output(
        &self,
        shape: &[usize],
        asked: Option<OutputLayout>,
    ) -> Result<OutputLayout, DetectorError> {
        let bad = |why: &str| {
            self.model_error(format!(
                "output has shape {shape:?}: {why}; expected [N, 4 + classes, boxes] (YOLOv8) or \
                 [N, boxes, 5 + classes] (YOLOv5), or set perception.detection.onnx.layout"
            ))
        };
        if shape.len() != 3 {
            return Err(bad("not rank 3"));
        }
        let (a, b) = (shape[1], shape[2]);
        let layout = asked.unwrap_or(if a < b {
            OutputLayout::YoloV8
        } else {
            OutputLayout::YoloV5
        });
        match layout {
            OutputLayout::YoloV8 if a < 5 => Err(bad("fewer than 4 box values + 1 class")),
            OutputLayout::YoloV5 if b < 6 => {
                Err(bad("fewer than 4 box values + objectness + 1 class"))
            }
            l => Ok(l),
        }
    }

    /// The model input's shape for `batch` frames.
    fn input_shape(&self, batch: usize) -> [usize; 4] {
        let (w, h) = self.size;
        match self.input {
            InputLayout::Nchw => [batch, 3, h, w],
            InputLayout::Nhwc => [batch, h, w, 3],
        }
    }

    fn plan(&mut self, batch: usize) -> Result<&Plan, DetectorError> {
        if !self.plans.contains_key(&batch) {
            let shape = self.input_shape(batch);
            let plan = self
                .model
                .clone()
                .with_input_fact(0, f32::fact(shape).into())
                .and_then(|m| m.into_optimized())
                .and_then(|m| m.into_runnable())
                .map_err(|e| {
                    self.model_error(format!(
                        "cannot run on input {shape:?}: {e:#} (its input layout or size may not be what the \
                         model expects: set perception.detection.onnx.input_size)"
                    ))
                })?;
            self.plans.insert(batch, plan);
        }
        Ok(&self.plans[&batch])
    }

    /// Run `batch` prepared inputs (`batch * 3 * h * w` values in the model's layout); the first output.
    fn run_batch(&mut self, data: &[f32], batch: usize) -> Result<Tensor, DetectorError> {
        let (w, h) = self.size;
        let shape: Vec<usize> = match self.input {
            InputLayout::Nchw => vec![batch, 3, h, w],
            InputLayout::Nhwc => vec![batch, h, w, 3],
        };
        let input =
            Tensor::from_shape(&shape, data).map_err(|e| self.model_error(e.to_string()))?;
        let plan = self.plan(batch)?;
        let out = plan
            .run(tvec!(input.into()))
            .map_err(|e| self.model_error(format!("inference failed: {e:#}")))?;
        let first = out
            .into_iter()
            .next()
            .ok_or_else(|| self.model_error("has no output".into()))?;
        first
            .into_tensor()
            .cast_to::<f32>()
            .map(|t| t.into_owned())
            .map_err(|e| self.model_error(format!("output is not numeric: {e}")))
    }

    /// Scale and offset from frame pixels to model input pixels: `input = frame * (sx, sy) + (px, py)`.
    fn mapping(&self, fw: u32, fh: u32) -> (f32, f32, f32, f32) {
        let (w, h) = (self.size.0 as f32, self.size.1 as f32);
        let (fw, fh) = (fw as f32, fh as f32);
        if self.cfg.letterbox {
            let s = (w / fw).min(h / fh);
            (s, s, 0.5 * (w - fw * s), 0.5 * (h - fh * s))
        } else {
            (w / fw, h / fh, 0.0, 0.0)
        }
    }

    /// One frame as model input values (the model's layout), appended to `out`.
    fn prepare(&self, f: &FrameInput<'_>, out: &mut Vec<f32>) {
        let (w, h) = self.size;
        let (fw, fh) = (f.camera.width, f.camera.height);
        let (sx, sy, px, py) = self.mapping(fw, fh);
        // The frame resized into its place in the input (bilinear via `image`), grey borders around it.
        let (nw, nh) = (
            ((fw as f32 * sx).round() as u32).clamp(1, w as u32),
            ((fh as f32 * sy).round() as u32).clamp(1, h as u32),
        );
        let frame = image::Rgb32FImage::from_fn(fw, fh, |x, y| {
            image::Rgb(f.rgb[(y * fw + x) as usize].to_array())
        });
        let resized = if (nw, nh) == (fw, fh) {
            frame
        } else {
            image::imageops::resize(&frame, nw, nh, image::imageops::FilterType::Triangle)
        };
        let (ox, oy) = (px.round() as i64, py.round() as i64);
        let (c, m, sd) = (self.cfg.pixel_scale, self.cfg.mean, self.cfg.std);
        let value = |x: usize, y: usize, ch: usize| -> f32 {
            let (rx, ry) = (x as i64 - ox, y as i64 - oy);
            let v = if rx >= 0 && ry >= 0 && (rx as u32) < nw && (ry as u32) < nh {
                resized.get_pixel(rx as u32, ry as u32)[ch]
            } else {
                114.0 / 255.0
            };
            (v * c - m[ch]) / sd[ch]
        };
        match self.input {
            InputLayout::Nchw => {
                for ch in 0..3 {
                    for y in 0..h {
                        for x in 0..w {
                            out.push(value(x, y, ch));
                        }
                    }
                }
            }
            InputLayout::Nhwc => {
                for y in 0..h {
                    for x in 0..w {
                        for ch in 0..3 {
                            out.push(value(x, y, ch));
                        }
                    }
                }
            }
        }
    }

    /// The boxes of frame `b` of an output, in frame pixels (`fw x fh`), after the threshold and NMS.
    fn decode(&self, out: &Tensor, b: usize, fw: u32, fh: u32) -> Vec<PixelBox> {
        let view = out.to_plain_array_view::<f32>().expect("cast to f32");
        let (n_boxes, n_values, obj) = match self.output {
            OutputLayout::YoloV8 => (out.shape()[2], out.shape()[1], false),
            OutputLayout::YoloV5 => (out.shape()[1], out.shape()[2], true),
        };
        let at = |n: usize, v: usize| match self.output {
            OutputLayout::YoloV8 => view[[b, v, n]],
            OutputLayout::YoloV5 => view[[b, n, v]],
        };
        let first_class = if obj { 5 } else { 4 };
        let (sx, sy, px, py) = self.mapping(fw, fh);
        let mut boxes = Vec::new();
        for n in 0..n_boxes {
            let objectness = if obj { at(n, 4) } else { 1.0 };
            let best = (first_class..n_values)
                .map(|v| (v - first_class, at(n, v)))
                .filter(|(c, _)| self.cfg.classes.is_empty() || self.cfg.classes.contains(c))
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let Some((class, score)) = best else { continue };
            let score = score * objectness;
            if score.is_nan() || score < self.confidence {
                continue;
            }
            let (cx, cy, w, h) = (at(n, 0), at(n, 1), at(n, 2), at(n, 3));
            let b = PixelBox {
                x0: (cx - 0.5 * w - px) / sx,
                y0: (cy - 0.5 * h - py) / sy,
                x1: (cx + 0.5 * w - px) / sx,
                y1: (cy + 0.5 * h - py) / sy,
                score,
                class,
            };
            if b.problem().is_none() {
                boxes.push(b);
            }
        }
        let mut kept = nms(boxes, self.cfg.iou);
        kept.truncate(MAX_BOXES);
        kept
    }

    /// Every frame's boxes (frame pixels), the frames run in batches of the model's batch size (all at once when
    /// the model leaves it open).
    pub fn boxes(
        &mut self,
        frames: &[FrameInput<'_>],
    ) -> Result<Vec<Vec<PixelBox>>, DetectorError> {
        let chunk = self.fixed_batch.unwrap_or(frames.len().max(1));
        let mut all = Vec::with_capacity(frames.len());
        for group in frames.chunks(chunk) {
            let (w, h) = self.size;
            let mut data = Vec::with_capacity(chunk * 3 * w * h);
            for f in group {
                self.prepare(f, &mut data);
            }
            data.resize(chunk * 3 * w * h, 0.0);
            let out = self.run_batch(&data, chunk)?;
            let shape = out.shape().to_vec();
            self.check_output(&shape, Some(self.output))?;
            for (b, f) in group.iter().enumerate() {
                all.push(self.decode(&out, b, f.camera.width, f.camera.height));
            }
        }
        Ok(all)
    }
}

impl OnnxDetector {
    /// The score threshold in force (the config's, else the model's own operating point, else 0.25).
    pub fn confidence(&self) -> f32 {
        self.confidence
    }

    /// Keep boxes scoring at least `confidence` from now on (an evaluation reads far below the operating point).
    pub fn set_confidence(&mut self, confidence: f32) {
        self.confidence = confidence;
    }
}

impl Detector for OnnxDetector {
    fn name(&self) -> String {
        format!("onnx:{}", self.path.display())
    }

    fn detect(&mut self, frames: &[FrameInput<'_>]) -> Result<Vec<Vec<Blob>>, DetectorError> {
        let boxes = self.boxes(frames)?;
        Ok(blobs_of_boxes(frames, boxes))
    }
}
