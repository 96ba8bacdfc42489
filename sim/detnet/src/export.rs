//! The trained network as ONNX (opset 13), in the YOLOv8 layout the `onnx:` detector reads: input `images`
//! `[N, 3, H, W]` RGB in 0..1 (the frame size fixed, the batch open), output `output0` `[N, 5, cells]` (centre x,
//! centre y, width, height in input pixels; the aircraft score). The graph is [`crate::net`]'s, wired by the same
//! [`net::wire`] operator for operator, so [`check`] can hold the two to a tolerance. The model's metadata records the frame size it was
//! trained for (`swarmtwin.frame_size`), which `onnx:` checks against the cameras.

use candle_core::Tensor;
use perception::detector::onnx_model::{Attr, Builder};
use tract_onnx::prelude::*;

use crate::error::DetError;
use crate::net::{self, Net, NetConfig, PIXEL_MEAN, PIXEL_STD, STRIDE};

/// The metadata key holding `WxH`.
pub const FRAME_SIZE_KEY: &str = "swarmtwin.frame_size";
/// The metadata key holding the score threshold the model flies with.
pub const CONFIDENCE_KEY: &str = "swarmtwin.confidence";

/// The ONNX bytes of a network with `weights` (by name, as [`crate::Trainer::weights`] gives them) for
/// `width x height` frames, flying at score `confidence`.
pub fn onnx(
    config: &NetConfig,
    weights: &[(String, Tensor)],
    (width, height): (u32, u32),
    confidence: f32,
) -> Result<Vec<u8>, DetError> {
    let (w, h) = (width as i64, height as i64);
    let (gw, gh) = (w / STRIDE as i64, h / STRIDE as i64);
    let cells = gw * gh;
    let get = |name: &str| -> Result<(Vec<i64>, Vec<f32>), DetError> {
        let t = weights
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t)
            .ok_or_else(|| DetError::Config {
                field: "net",
                message: format!("the weights lack {name}"),
            })?;
        Ok((
            t.dims().iter().map(|&d| d as i64).collect(),
            t.flatten_all()?.to_vec1::<f32>()?,
        ))
    };
    let mut b = Builder::default();
    b.input("images", &[-1, 3, h, w])
        .output("output0", &[-1, 5, cells])
        .metadata(FRAME_SIZE_KEY, &format!("{width}x{height}"))
        .metadata(CONFIDENCE_KEY, &confidence.to_string())
        .metadata(
            "swarmtwin.model",
            "detnet CenterNet-style, stride 4, one class (aircraft)",
        )
        .constant("inv_std", &[1], vec![1.0 / PIXEL_STD])
        .constant("neg_mean", &[1], vec![-(PIXEL_MEAN / PIXEL_STD)])
        .node("Mul", &["images", "inv_std"], "scaled", vec![])
        .node("Add", &["scaled", "neg_mean"], "x", vec![]);
    let mut graph = OnnxGraph {
        b: &mut b,
        layers: config.layers(),
        weights: &get,
    };
    let [z, off, sz] = net::wire(&mut graph, "x".to_string())?;
    b.constant("grid", &[1, 2, gh, gw], net::grid(gh as usize, gw as usize))
        .constant("stride", &[1], vec![STRIDE as f32])
        .constant_i64("flat", vec![0, 5, -1])
        .node("Add", &[&off, "grid"], "cell_centre", vec![])
        .node("Mul", &["cell_centre", "stride"], "centre", vec![])
        .node("Exp", &[&sz], "box_size", vec![])
        .node(
            "MaxPool",
            &[&z],
            "heat_max",
            vec![
                ("kernel_shape", Attr::Ints(vec![3, 3])),
                ("strides", Attr::Ints(vec![1, 1])),
                ("pads", Attr::Ints(vec![1, 1, 1, 1])),
            ],
        )
        .node("Equal", &[&z, "heat_max"], "is_peak", vec![])
        .node("Cast", &["is_peak"], "peak", vec![("to", Attr::Int(1))])
        .node("Sigmoid", &[&z], "probability", vec![])
        .node("Mul", &["probability", "peak"], "score", vec![])
        .node(
            "Concat",
            &["centre", "box_size", "score"],
            "grid_out",
            vec![("axis", Attr::Int(1))],
        )
        .node("Reshape", &["grid_out", "flat"], "output0", vec![]);
    Ok(b.encode())
}

/// [`net::Graph`] as ONNX nodes: each value is the name of a node's output.
struct OnnxGraph<'a, F> {
    b: &'a mut Builder,
    layers: [net::Layer; 10],
    /// A weight's dims and values by name.
    weights: &'a F,
}

impl<F> OnnxGraph<'_, F>
where
    F: Fn(&str) -> Result<(Vec<i64>, Vec<f32>), DetError>,
{
    /// A `Conv` node with the weights `<prefix>.weight` and `<prefix>.bias`.
    fn conv_node(
        &mut self,
        prefix: &str,
        input: &str,
        out: &str,
        (kernel, stride, group): (usize, usize, usize),
    ) -> Result<(), DetError> {
        let (wn, bn) = (format!("{prefix}.weight"), format!("{prefix}.bias"));
        let (wd, wv) = (self.weights)(&wn)?;
        let (bd, bv) = (self.weights)(&bn)?;
        let pad = (kernel / 2) as i64;
        self.b.constant(&wn, &wd, wv).constant(&bn, &bd, bv).node(
            "Conv",
            &[input, &wn, &bn],
            out,
            vec![
                ("kernel_shape", Attr::Ints(vec![kernel as i64; 2])),
                ("strides", Attr::Ints(vec![stride as i64; 2])),
                ("pads", Attr::Ints(vec![pad; 4])),
                ("group", Attr::Int(group as i64)),
            ],
        );
        Ok(())
    }
}

impl<F> net::Graph for OnnxGraph<'_, F>
where
    F: Fn(&str) -> Result<(Vec<i64>, Vec<f32>), DetError>,
{
    type Value = String;
    type Error = DetError;
    fn conv(&mut self, layer: usize, input: &String, relu: bool) -> Result<String, DetError> {
        let l = self.layers[layer];
        let out = format!("{}.conv", l.name);
        if l.separable {
            let dw = format!("{}.dw", l.name);
            let dw_out = format!("{dw}.conv");
            self.conv_node(&dw, input, &dw_out, (l.kernel, 1, l.cin))?;
            self.conv_node(&format!("{}.pw", l.name), &dw_out, &out, (1, 1, 1))?;
        } else {
            self.conv_node(l.name, input, &out, (l.kernel, l.stride, 1))?;
        }
        if !relu {
            return Ok(out);
        }
        let r = format!("{}.relu", l.name);
        self.b.node("Relu", &[&out], &r, vec![]);
        Ok(r)
    }
    fn merge(&mut self, fine: &String, coarse: &String) -> Result<String, DetError> {
        self.b
            .constant("up_scales", &[4], vec![1.0, 1.0, 2.0, 2.0])
            .node(
                "Resize",
                &[coarse, "", "up_scales"],
                "up",
                vec![
                    ("mode", Attr::Str("nearest")),
                    ("coordinate_transformation_mode", Attr::Str("asymmetric")),
                    ("nearest_mode", Attr::Str("floor")),
                ],
            )
            .node("Add", &[fine, "up"], "merged_sum", vec![])
            .node("Relu", &["merged_sum"], "merged", vec![]);
        Ok("merged".to_string())
    }
}

/// What [`check`] measured: candle's outputs against the ONNX model's under tract, on the same frames.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportCheck {
    pub frames: usize,
    /// Largest absolute difference over every output value.
    pub max_abs_diff: f32,
    /// Largest `|tract − candle| / max(1, |candle|)`: the difference relative to the value where it exceeds 1
    /// (box centres and sizes are pixels, up to the frame's width; f32 sums in another order differ by about
    /// 1e-6 of them), absolute below (the scores).
    pub max_rel_diff: f32,
    /// Largest absolute difference of the scores alone.
    pub max_score_diff: f32,
}

/// Candle's decoded outputs for `input` `[N, 3, H, W]`.
pub fn candle_outputs(net: &Net, input: &Tensor) -> Result<Tensor, DetError> {
    Ok(net::decode(&net.forward(input)?)?)
}

/// Run the ONNX model `bytes` with tract on `input` and compare with `candle` (`[N, 5, cells]`).
pub fn check(bytes: &[u8], input: &Tensor, candle: &Tensor) -> Result<ExportCheck, DetError> {
    let (n, c, h, w) = input.dims4()?;
    let err = |e: String| DetError::Config {
        field: "export",
        message: format!("the exported model does not run under tract: {e}"),
    };
    let model = tract_onnx::onnx()
        .model_for_read(&mut std::io::Cursor::new(bytes))
        .and_then(|m| m.with_input_fact(0, f32::fact([n, c, h, w]).into()))
        .and_then(|m| m.into_optimized())
        .and_then(|m| m.into_runnable())
        .map_err(|e| err(format!("{e:#}")))?;
    let data = input.flatten_all()?.to_vec1::<f32>()?;
    let x = tract_ndarray::Array4::from_shape_vec((n, c, h, w), data)
        .map_err(|e| err(e.to_string()))?;
    let out = model
        .run(tvec!(Tensor4::from(x).into()))
        .map_err(|e| err(format!("{e:#}")))?;
    let got = out[0]
        .to_plain_array_view::<f32>()
        .map_err(|e| err(e.to_string()))?
        .iter()
        .copied()
        .collect::<Vec<f32>>();
    let want = candle.flatten_all()?.to_vec1::<f32>()?;
    if got.len() != want.len() {
        return Err(err(format!(
            "{} output values, candle gives {}",
            got.len(),
            want.len()
        )));
    }
    let (_, rows, cells) = candle.dims3()?;
    let mut max_abs = 0.0f32;
    let mut max_score = 0.0f32;
    let mut max_rel = 0.0f32;
    for (i, (a, b)) in got.iter().zip(&want).enumerate() {
        let d = (a - b).abs();
        max_abs = max_abs.max(d);
        max_rel = max_rel.max(d / b.abs().max(1.0));
        if (i / cells) % rows == 4 {
            max_score = max_score.max(d);
        }
    }
    Ok(ExportCheck {
        frames: n,
        max_abs_diff: max_abs,
        max_rel_diff: max_rel,
        max_score_diff: max_score,
    })
}

type Tensor4 = tract_onnx::prelude::Tensor;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::{TrainConfig, Trainer};

    #[test]
    fn a_separable_net_exports_as_grouped_convolutions() {
        let mut config = TrainConfig::default();
        config.net.separable = true;
        let t = Trainer::new(config).unwrap();
        let (w, h) = (64u32, 48u32);
        let bytes = onnx(&t.config.net, &t.weights(), (w, h), 0.4).unwrap();
        let input = Tensor::rand(0f32, 1f32, (2, 3, 48, 64), &candle_core::Device::Cpu).unwrap();
        let c = check(&bytes, &input, &candle_outputs(&t.net, &input).unwrap()).unwrap();
        assert!(c.max_rel_diff <= 1e-4 && c.max_score_diff <= 1e-4, "{c:?}");
    }

    #[test]
    fn the_onnx_graph_gives_candles_outputs_under_tract() {
        let t = Trainer::new(TrainConfig::default()).unwrap();
        let (w, h) = (128u32, 72u32);
        let bytes = onnx(&t.config.net, &t.weights(), (w, h), 0.4).unwrap();
        let input = Tensor::rand(
            0f32,
            1f32,
            (3, 3, h as usize, w as usize),
            &candle_core::Device::Cpu,
        )
        .unwrap();
        let out = candle_outputs(&t.net, &input).unwrap();
        assert_eq!(out.dims3().unwrap(), (3, 5, 32 * 18));
        let c = check(&bytes, &input, &out).unwrap();
        assert!(c.max_rel_diff <= 1e-4 && c.max_score_diff <= 1e-4, "{c:?}");
        // The frame size is in the model's metadata, where `onnx:` reads it.
        let model = tract_onnx::onnx()
            .model_for_read(&mut std::io::Cursor::new(&bytes))
            .unwrap();
        let size = model.properties[perception::detector::onnx::FRAME_SIZE_PROPERTY]
            .to_plain_array_view::<String>()
            .unwrap()
            .iter()
            .next()
            .cloned();
        assert_eq!(size.as_deref(), Some("128x72"));
        // `onnx:` flies it at its own threshold unless the config sets one.
        let path = tempfile::tempdir().unwrap();
        let file = path.path().join("m.onnx");
        std::fs::write(&file, &bytes).unwrap();
        let mut cfg = swarm::perception::OnnxConfig::default();
        let own =
            perception::detector::onnx::OnnxDetector::load_for(&file, &cfg, Some((w, h))).unwrap();
        assert_eq!(own.confidence(), 0.4);
        cfg.confidence = Some(0.3);
        let set =
            perception::detector::onnx::OnnxDetector::load_for(&file, &cfg, Some((w, h))).unwrap();
        assert_eq!(set.confidence(), 0.3);
        // On other cameras it is refused, naming both sizes.
        let err = perception::detector::onnx::OnnxDetector::load_for(&file, &cfg, Some((64, 48)))
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains("trained for 128x72") && err.contains("64x48"),
            "{err}"
        );
    }
}
