//! The network: a small CenterNet-style single-stage detector for the UAV camera's own size (one class,
//! aircraft). Input `[N, 3, H, W]`, RGB in 0..1 (the frame as camera perception hands it to a detector); `H` and
//! `W` multiples of 8. Three 3x3 stride-2 convolutions take it to stride 8 for context; a lateral 1x1 and a
//! nearest-neighbour upsample bring that back to stride 4, where the heads sit: a heatmap logit per cell (the
//! chance that an aircraft's box centre falls in it), the centre's offset in the cell (in cells) and the box's
//! log width and height (in pixels).
//!
//! Why stride 4 and not YOLO's 8-32: at 256x144 most aircraft boxes are a few pixels (a quadrotor seen edge-on at
//! 30 m is about 3 x 1 px). A stride-4 cell still has its own centre for two aircraft 4 px apart, and the stride-2
//! stem sees every pixel at full resolution. The receptive field at the heads is about 60 px: enough to see a
//! near fixed-wing whole and a sky-or-ground background around a far one.
//!
//! `separable = true` makes the stride-1 3x3 convolutions depthwise 3x3 then pointwise 1x1: about a sixth of the
//! multiply-adds at these widths, so a network twice as wide (16 / 48 / 64) costs what the full 16 / 24 / 32 one
//! does per frame. It is not the default: on the demo site it scored within the spread of training runs of the
//! full one (docs/src/benchmarks.md) and trains 1.7 times slower on a CPU.
//!
//! [`decode`] turns the heads into the YOLOv8 output layout (`[N, 5, cells]`: centre x, centre y, width, height in
//! input pixels, then the score). The score is kept only at a heatmap peak (its 3x3 max), CenterNet's NMS, so
//! each aircraft gives one box. [`crate::export`] writes the same graph as ONNX.

use candle_core::{DType, Module, Result, Tensor};
use candle_nn::{Conv2d, Conv2dConfig, Init, VarBuilder};
use serde::{Deserialize, Serialize};

/// The heads' stride: input pixels per heatmap cell.
pub const STRIDE: usize = 4;
/// Sizes must be multiples of this (three stride-2 stages).
pub const SIZE_MULTIPLE: u32 = 8;
/// The input normalisation inside the network: `(rgb − PIXEL_MEAN) / PIXEL_STD`.
pub const PIXEL_MEAN: f32 = 0.45;
pub const PIXEL_STD: f32 = 0.25;
/// The heatmap bias at initialisation: sigmoid(−2.19) = 0.1, CenterNet's prior, so that the many empty cells do
/// not swamp the first steps.
const HEAT_PRIOR_BIAS: f64 = -2.19;

/// The network's widths (channels per stage).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct NetConfig {
    /// Channels at stride 2 (the stem).
    pub stem: usize,
    /// Channels at stride 4, where the heads are.
    pub fine: usize,
    /// Channels at stride 8 (context).
    pub coarse: usize,
    /// The stride-1 3x3 convolutions (`fine`, `coarse`, `merge`) as depthwise 3x3 then pointwise 1x1
    /// (MobileNet's separable convolution, without a non-linearity between): about an eighth of the
    /// multiply-adds at these widths, so the heads can be wider for the same frame rate.
    pub separable: bool,
}

impl Default for NetConfig {
    fn default() -> Self {
        Self {
            stem: 16,
            fine: 24,
            coarse: 32,
            separable: false,
        }
    }
}

/// One convolution of the network: its name (the weights' key prefix), shape and stride.
#[derive(Debug, Clone, Copy)]
pub struct Layer {
    pub name: &'static str,
    pub cin: usize,
    pub cout: usize,
    pub kernel: usize,
    pub stride: usize,
    /// Depthwise `kernel` x `kernel` (`<name>.dw.*`, `cin` groups) then pointwise 1x1 (`<name>.pw.*`).
    pub separable: bool,
}

impl NetConfig {
    /// The layers in order; [`Net::forward`] and the ONNX export wire them the same way.
    pub fn layers(&self) -> [Layer; 10] {
        let sep = self.separable;
        let l = |name, cin, cout, kernel, stride| Layer {
            name,
            cin,
            cout,
            kernel,
            stride,
            separable: sep && kernel == 3 && stride == 1,
        };
        let (s, f, c) = (self.stem, self.fine, self.coarse);
        [
            l("stem", 3, s, 3, 2),
            l("down4", s, f, 3, 2),
            l("fine", f, f, 3, 1),
            l("down8", f, c, 3, 2),
            l("coarse", c, c, 3, 1),
            l("lateral", c, f, 1, 1),
            l("merge", f, f, 3, 1),
            l("heat", f, 1, 1, 1),
            l("offset", f, 2, 1, 1),
            l("size", f, 2, 1, 1),
        ]
    }

    /// Every width at least one channel (the `net.*` rows of the config reference).
    pub fn check(&self) -> Result<()> {
        self.check_into(&mut ranges::Ranges::default())
            .map_err(candle_core::Error::wrap)
    }

    /// [`check`](Self::check), noting each field's range in `ck`.
    pub fn check_into(
        &self,
        ck: &mut ranges::Ranges,
    ) -> std::result::Result<(), ranges::OutOfRange> {
        for (field, v) in [
            ("net.stem", self.stem),
            ("net.fine", self.fine),
            ("net.coarse", self.coarse),
        ] {
            ck.check(field, v.to_string(), v >= 1, ">= 1 channel")?;
        }
        Ok(())
    }
}

/// The heads' raw outputs at stride 4: `heat` `[N, 1, h, w]` (logits), `offset` `[N, 2, h, w]` (cells),
/// `size` `[N, 2, h, w]` (log pixels).
pub struct Head {
    pub heat: Tensor,
    pub offset: Tensor,
    pub size: Tensor,
}

pub struct Net {
    pub config: NetConfig,
    convs: Vec<Op>,
}

/// One layer's operation: a full convolution, or a depthwise one followed by a pointwise one.
enum Op {
    Full(Conv2d),
    Separable {
        /// `[c, 1, k, k]`.
        dw_weight: Tensor,
        dw_bias: Tensor,
        pw: Conv2d,
    },
}

impl Op {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        match self {
            Op::Full(c) => c.forward(x),
            Op::Separable {
                dw_weight,
                dw_bias,
                pw,
            } => pw.forward(&depthwise(x, dw_weight, dw_bias)?),
        }
    }
}

/// A stride-1 depthwise convolution with zero padding `k / 2`: `weight` `[c, 1, k, k]`, `bias` `[c]`. The `k²`
/// shifted copies of `x` are stacked `[c, k², n·h·w]` and weighted by one batched matrix product per channel,
/// which candle differentiates quickly (its grouped `conv2d` runs one convolution per channel).
pub fn depthwise(x: &Tensor, weight: &Tensor, bias: &Tensor) -> Result<Tensor> {
    let (n, c, h, w) = x.dims4()?;
    let k = weight.dim(2)?;
    let pad = k / 2;
    let xp = x.pad_with_zeros(2, pad, pad)?.pad_with_zeros(3, pad, pad)?;
    let mut taps = Vec::with_capacity(k * k);
    for ky in 0..k {
        for kx in 0..k {
            taps.push(xp.narrow(2, ky, h)?.narrow(3, kx, w)?);
        }
    }
    // [k², n, c, h, w] -> [c, k², n·h·w]
    let stacked = Tensor::stack(&taps, 0)?
        .permute((2, 0, 1, 3, 4))?
        .reshape((c, k * k, n * h * w))?;
    let out = weight
        .reshape((c, 1, k * k))?
        .matmul(&stacked)?
        .reshape((c, n, h, w))?
        .permute((1, 0, 2, 3))?;
    out.broadcast_add(&bias.reshape((1, c, 1, 1))?)
}

impl Net {
    /// The network's variables under `vb` (`<layer>.weight`, `<layer>.bias`; `<layer>.dw.*` and `<layer>.pw.*`
    /// for a separable one). Backed by a new `VarMap` they start with zero weights and the biases' priors:
    /// [`init_weights`] draws the weights.
    pub fn new(config: NetConfig, vb: VarBuilder) -> Result<Self> {
        config.check()?;
        // Drawn by [`init_weights`] from a seeded stream (candle's CPU `randn` is not seeded).
        let conv = |vb: VarBuilder, cin: usize, cout: usize, kernel: usize, stride, bias_init| {
            let weight =
                vb.get_with_hints((cout, cin, kernel, kernel), "weight", Init::Const(0.0))?;
            let bias = vb.get_with_hints(cout, "bias", Init::Const(bias_init))?;
            Ok::<_, candle_core::Error>(Conv2d::new(
                weight,
                Some(bias),
                Conv2dConfig {
                    padding: kernel / 2,
                    stride,
                    dilation: 1,
                    groups: 1,
                    cudnn_fwd_algo: None,
                },
            ))
        };
        let convs = config
            .layers()
            .iter()
            .map(|l| {
                let vb = vb.pp(l.name);
                let bias_init = if l.name == "heat" {
                    HEAT_PRIOR_BIAS
                } else {
                    0.0
                };
                if l.separable {
                    let dw = vb.pp("dw");
                    Ok(Op::Separable {
                        dw_weight: dw.get_with_hints(
                            (l.cin, 1, l.kernel, l.kernel),
                            "weight",
                            Init::Const(0.0),
                        )?,
                        dw_bias: dw.get_with_hints(l.cin, "bias", Init::Const(0.0))?,
                        pw: conv(vb.pp("pw"), l.cin, l.cout, 1, 1, bias_init)?,
                    })
                } else {
                    Ok(Op::Full(conv(
                        vb, l.cin, l.cout, l.kernel, l.stride, bias_init,
                    )?))
                }
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { config, convs })
    }

    /// The heads for a batch `x` `[N, 3, H, W]` of RGB in 0..1.
    pub fn forward(&self, x: &Tensor) -> Result<Head> {
        let (_, c, h, w) = x.dims4()?;
        let m = SIZE_MULTIPLE as usize;
        if c != 3 || !h.is_multiple_of(m) || !w.is_multiple_of(m) {
            candle_core::bail!(
                "net input [N, {c}, {h}, {w}]: expected 3 channels and sides multiple of {m}"
            );
        }
        let x = x.affine(1.0 / PIXEL_STD as f64, -(PIXEL_MEAN / PIXEL_STD) as f64)?;
        let [heat, offset, size] = wire(&mut CandleGraph(&self.convs), x)?;
        Ok(Head { heat, offset, size })
    }
}

/// The operations the network is wired from, on some value type: [`Net::forward`] runs them on candle tensors,
/// the ONNX export writes them as nodes, so that [`wire`] holds the network's graph once for both.
pub trait Graph {
    type Value;
    type Error;
    /// The layer `layer` (an index into [`NetConfig::layers`]) on `x`, then a ReLU where `relu`.
    fn conv(
        &mut self,
        layer: usize,
        x: &Self::Value,
        relu: bool,
    ) -> std::result::Result<Self::Value, Self::Error>;
    /// `relu(fine + upsample_nearest_2x(coarse))`.
    fn merge(
        &mut self,
        fine: &Self::Value,
        coarse: &Self::Value,
    ) -> std::result::Result<Self::Value, Self::Error>;
}

/// The network from the normalised input `x` to its three heads (heat, offset, size), layer by layer in
/// [`NetConfig::layers`]' order.
pub fn wire<G: Graph>(g: &mut G, x: G::Value) -> std::result::Result<[G::Value; 3], G::Error> {
    let s2 = g.conv(0, &x, true)?;
    let s4 = g.conv(1, &s2, true)?;
    let f4 = g.conv(2, &s4, true)?;
    let s8 = g.conv(3, &f4, true)?;
    let c8 = g.conv(4, &s8, true)?;
    let l8 = g.conv(5, &c8, false)?;
    let merged = g.merge(&f4, &l8)?;
    let m4 = g.conv(6, &merged, true)?;
    Ok([
        g.conv(7, &m4, false)?,
        g.conv(8, &m4, false)?,
        g.conv(9, &m4, false)?,
    ])
}

/// [`Graph`] on candle tensors, over a net's layers.
struct CandleGraph<'a>(&'a [Op]);

impl Graph for CandleGraph<'_> {
    type Value = Tensor;
    type Error = candle_core::Error;
    fn conv(&mut self, layer: usize, x: &Tensor, relu: bool) -> Result<Tensor> {
        let y = self.0[layer].forward(x)?;
        if relu { y.relu() } else { Ok(y) }
    }
    fn merge(&mut self, fine: &Tensor, coarse: &Tensor) -> Result<Tensor> {
        let (_, _, h, w) = fine.dims4()?;
        (fine + coarse.upsample_nearest2d(h, w)?)?.relu()
    }
}

/// He initialisation (`N(0, 2 / fan_in)`) of every `*.weight` among `vars`, from a stream seeded by `seed`.
pub fn init_weights(vars: &[(String, candle_core::Var)], seed: u64) -> Result<()> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x0de7_0000);
    for (name, v) in vars {
        if name.ends_with(".weight") {
            let dims = v.dims();
            let fan_in: usize = dims[1..].iter().product();
            let sd = (2.0 / fan_in as f64).sqrt() as f32;
            let values: Vec<f32> = (0..v.elem_count())
                .map(|_| rng.sample::<f32, _>(rand_distr::StandardNormal) * sd)
                .collect();
            v.set(&Tensor::from_vec(values, dims, v.device())?)?;
        }
    }
    Ok(())
}

/// The cell grid `[1, 2, h, w]`: each cell's column and row index.
pub fn grid(h: usize, w: usize) -> Vec<f32> {
    let mut g = vec![0.0f32; 2 * h * w];
    for y in 0..h {
        for x in 0..w {
            g[y * w + x] = x as f32;
            g[h * w + y * w + x] = y as f32;
        }
    }
    g
}

/// The heads in the YOLOv8 layout `[N, 5, h * w]`: box centre `(cell + offset) * STRIDE`, size `exp(size)`
/// (input pixels), score `sigmoid(heat)` at the cells that are their 3x3 neighbourhood's maximum, 0 elsewhere.
pub fn decode(head: &Head) -> Result<Tensor> {
    let (n, _, h, w) = head.heat.dims4()?;
    let dev = head.heat.device();
    // Edge replication leaves each window's maximum as with −inf padding (ONNX MaxPool's).
    let padded = head.heat.pad_with_same(2, 1, 1)?.pad_with_same(3, 1, 1)?;
    let pooled = padded.max_pool2d_with_stride(3, 1)?;
    let peak = head.heat.eq(&pooled)?.to_dtype(DType::F32)?;
    let score = (candle_nn::ops::sigmoid(&head.heat)? * peak)?;
    let g = Tensor::from_vec(grid(h, w), (1, 2, h, w), dev)?;
    let centre = (head.offset.broadcast_add(&g)? * STRIDE as f64)?;
    let size = head.size.exp()?;
    Tensor::cat(&[&centre, &size, &score], 1)?.reshape((n, 5, h * w))
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;
    use candle_nn::VarMap;

    #[test]
    fn depthwise_equals_candles_grouped_convolution() {
        let dev = Device::Cpu;
        let x = Tensor::randn(0f32, 1f32, (2, 5, 9, 12), &dev).unwrap();
        let w = Tensor::randn(0f32, 1f32, (5, 1, 3, 3), &dev).unwrap();
        let b = Tensor::randn(0f32, 1f32, 5, &dev).unwrap();
        let ours = depthwise(&x, &w, &b).unwrap();
        let reference = x
            .conv2d(&w, 1, 1, 1, 5)
            .unwrap()
            .broadcast_add(&b.reshape((1, 5, 1, 1)).unwrap())
            .unwrap();
        let d = (ours - reference)
            .unwrap()
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(d < 1e-5, "{d}");
    }

    #[test]
    fn separable_and_full_nets_have_the_same_heads() {
        for separable in [true, false] {
            let vm = VarMap::new();
            let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
            let config = NetConfig {
                separable,
                ..NetConfig::default()
            };
            let net = Net::new(config, vb).unwrap();
            let names: Vec<String> = vm.data().lock().unwrap().keys().cloned().collect();
            let has = |n: &str| names.iter().any(|m| m == n);
            assert_eq!(has("fine.dw.weight"), separable, "{names:?}");
            assert_eq!(has("merge.pw.bias"), separable, "{names:?}");
            assert_eq!(has("fine.weight"), !separable, "{names:?}");
            assert!(has("down4.weight"), "{names:?}");
            let x = Tensor::rand(0f32, 1f32, (1, 3, 72, 128), &Device::Cpu).unwrap();
            let heat = net.forward(&x).unwrap().heat;
            assert_eq!(heat.dims4().unwrap(), (1, 1, 18, 32));
        }
    }

    #[test]
    fn heads_are_at_stride_4_and_decode_keeps_only_peaks() {
        let vm = VarMap::new();
        let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
        let net = Net::new(NetConfig::default(), vb).unwrap();
        let mut vars: Vec<_> = vm.data().lock().unwrap().clone().into_iter().collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        init_weights(&vars, 1).unwrap();
        let x = Tensor::rand(0f32, 1f32, (2, 3, 72, 128), &Device::Cpu).unwrap();
        let head = net.forward(&x).unwrap();
        assert_eq!(head.heat.dims4().unwrap(), (2, 1, 18, 32));
        assert_eq!(head.offset.dims4().unwrap(), (2, 2, 18, 32));
        let out = decode(&head).unwrap();
        assert_eq!(out.dims3().unwrap(), (2, 5, 18 * 32));
        let v = out.to_vec3::<f32>().unwrap();
        let heat = head.heat.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        for (b, frame) in v.iter().enumerate() {
            for (cell, &score) in frame[4].iter().enumerate() {
                let (y, x) = (cell / 32, cell % 32);
                let at = |yy: usize, xx: usize| heat[b * 18 * 32 + yy * 32 + xx];
                let here = at(y, x);
                let mut best = f32::NEG_INFINITY;
                for dy in -1i32..=1 {
                    for dx in -1i32..=1 {
                        let (yy, xx) = (y as i32 + dy, x as i32 + dx);
                        if (0..18).contains(&yy) && (0..32).contains(&xx) {
                            best = best.max(at(yy as usize, xx as usize));
                        }
                    }
                }
                let expect = if here == best {
                    1.0 / (1.0 + (-here).exp())
                } else {
                    0.0
                };
                assert!((score - expect).abs() < 1e-6);
            }
        }
        // The first cell's centre is its offset (cells) times the stride.
        let off = head.offset.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert!((v[0][0][0] - off[0] * 4.0).abs() < 1e-5);
        assert!(
            net.forward(&Tensor::zeros((1, 3, 70, 128), DType::F32, &Device::Cpu).unwrap())
                .is_err()
        );
    }
}
