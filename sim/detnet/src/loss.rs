//! CenterNet's losses on a batch: a penalty-reduced focal loss on the heatmap, L1 on the offset and log size, and
//! GIoU on the regressed boxes, at the cells near each centre.

use candle_core::Tensor;

use crate::net::{Head, STRIDE};

/// The three losses of a batch, each a scalar.
pub struct LossTerms {
    pub heat: Tensor,
    pub offset: Tensor,
    pub size: Tensor,
    pub iou: Tensor,
}

/// A batch's targets, as [`crate::sample::Targets`] stacked.
pub struct LossTargets {
    pub heat: Tensor,
    pub offset: Tensor,
    pub size: Tensor,
    pub centre: Tensor,
    pub regress: Tensor,
}

/// CenterNet's losses: the focal loss `−(1−p)^α log p` at centres and `−(1−y)^β p^α log(1−p)` elsewhere, with `y`
/// the Gaussian target, over the number of centres (at least 1); L1 of offset and log size weighted by `regress`,
/// over its sum.
pub fn losses(
    head: &Head,
    t: &LossTargets,
    (alpha, beta): (i32, i32),
) -> candle_core::Result<LossTerms> {
    let (heat, centre) = (&t.heat, &t.centre);
    let z = &head.heat;
    let n = (centre.sum_all()?.to_scalar::<f32>()? as f64).max(1.0);
    // log sigmoid(z) = min(z, 0) − log(1 + exp(−|z|)), stable for any z.
    let soft = (z.abs()?.neg()?.exp()? + 1.0)?.log()?;
    let log_p = (z.minimum(0.0)? - &soft)?;
    let log_q = ((z.neg()?).minimum(0.0)? - &soft)?;
    let p = candle_nn::ops::sigmoid(z)?;
    let q = (1.0 - &p)?;
    let not_centre = (1.0 - centre)?;
    let neg_w = ((1.0 - heat)?.powf(beta as f64)? * not_centre)?;
    let pos = (q.powf(alpha as f64)? * log_p)?.mul(centre)?;
    let neg = (p.powf(alpha as f64)? * log_q)?.mul(&neg_w)?;
    let heat_loss = ((pos + neg)?.sum_all()?.neg()? / n)?;
    let weight = (t.regress.sum_all()?.to_scalar::<f32>()? as f64).max(1.0);
    let l1 = |pred: &Tensor, target: &Tensor| -> candle_core::Result<Tensor> {
        (pred - target)?
            .abs()?
            .broadcast_mul(&t.regress)?
            .sum_all()?
            / weight
    };
    let giou = giou(&head.offset, &head.size, &t.offset, &t.size)?;
    Ok(LossTerms {
        heat: heat_loss,
        offset: l1(&head.offset, &t.offset)?,
        size: l1(&head.size, &t.size)?,
        iou: ((1.0 - giou)?.broadcast_mul(&t.regress)?.sum_all()? / weight)?,
    })
}

/// The generalised IoU, per cell `[N, 1, h, w]`, of the boxes given as centre offsets from the cell (cells) and
/// log sizes (pixels): predicted against target. Both centres are relative to the same cell, so the grid cancels.
pub fn giou(
    offset: &Tensor,
    size: &Tensor,
    t_offset: &Tensor,
    t_size: &Tensor,
) -> candle_core::Result<Tensor> {
    let s = STRIDE as f64;
    let edges = |off: &Tensor, sz: &Tensor| -> candle_core::Result<[Tensor; 4]> {
        let c = (off * s)?;
        let half = (sz.exp()? * 0.5)?;
        let (cx, cy) = (c.narrow(1, 0, 1)?, c.narrow(1, 1, 1)?);
        let (hw, hh) = (half.narrow(1, 0, 1)?, half.narrow(1, 1, 1)?);
        Ok([(&cx - &hw)?, (&cy - &hh)?, (&cx + &hw)?, (&cy + &hh)?])
    };
    let [px0, py0, px1, py1] = edges(offset, size)?;
    let [tx0, ty0, tx1, ty1] = edges(t_offset, t_size)?;
    let iw = (px1.minimum(&tx1)? - px0.maximum(&tx0)?)?.relu()?;
    let ih = (py1.minimum(&ty1)? - py0.maximum(&ty0)?)?.relu()?;
    let inter = (iw * ih)?;
    let pa = ((&px1 - &px0)? * (&py1 - &py0)?)?;
    let ta = ((&tx1 - &tx0)? * (&ty1 - &ty0)?)?;
    let union = ((pa + ta)? - &inter)?;
    let cw = (px1.maximum(&tx1)? - px0.minimum(&tx0)?)?;
    let ch = (py1.maximum(&ty1)? - py0.minimum(&ty0)?)?;
    let hull = (cw * ch)?;
    let iou = (&inter / (&union + 1e-7)?)?;
    iou - ((&hull - &union)? / (&hull + 1e-7)?)?
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn giou_is_one_for_the_same_box_and_falls_with_a_shift() {
        let dev = Device::Cpu;
        let t = |v: &[f32]| Tensor::from_slice(v, (1, 2, 1, 1), &dev).unwrap();
        let g = |o: &[f32], s: &[f32]| {
            giou(&t(o), &t(s), &t(&[0.5, 0.5]), &t(&[8f32.ln(), 2f32.ln()]))
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()[0]
        };
        assert!((g(&[0.5, 0.5], &[8f32.ln(), 2f32.ln()]) - 1.0).abs() < 1e-5);
        // One pixel (a quarter cell) down: 8 x 1 of 8 x 2 overlap, IoU 1/3, the hull is the union.
        assert!((g(&[0.5, 0.75], &[8f32.ln(), 2f32.ln()]) - 1.0 / 3.0).abs() < 1e-5);
        // Apart: negative.
        assert!(g(&[3.5, 0.5], &[8f32.ln(), 2f32.ln()]) < 0.0);
    }
}
