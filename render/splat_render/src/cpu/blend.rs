//! Front-to-back blending of one 16×16 tile: the reference's per-pixel rule (`reference::rasterize`) over a row of
//! 16 pixels at a time as two 8-lane SIMD vectors (`wide`, SSE2/AVX/NEON), with masks in place of the reference's
//! branches. Alphas come from [`exp_neg`], a polynomial `exp` (relative error below 3e-7); everything else is the
//! same arithmetic in the same order as the reference.

use glam::{Vec2, Vec3};
use wide::{f32x8, i32x8};

use crate::reference::{Blended, resolve};
use crate::types::{ALPHA_MAX, ALPHA_MIN, MeshSample, T_MIN, TILE};

/// Tile side in pixels.
pub(crate) const T: usize = TILE as usize;
/// Lanes per vector, and vectors per tile row.
pub(crate) const L: usize = 8;
pub(crate) const H: usize = T / L;

/// A projected splat as the blend reads it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Splat2d {
    pub(crate) mean: Vec2,
    /// Inverse 2-D covariance `(a, b, c)`.
    pub(crate) conic: Vec3,
    pub(crate) opacity: f32,
    pub(crate) depth: f32,
    pub(crate) colour: Vec3,
    /// Half-height of the rows where the splat's alpha can reach the cut ([`crate::types::alpha_extent`]): rows
    /// beyond it are skipped, as the reference's alpha test would skip every pixel there.
    pub(crate) reach_y: f32,
}

/// `exp(x)` lane by lane for `x ≤ 0` (clamped to [−87, 0]; below −87 it underflows anyway): Cody–Waite reduction
/// by ln 2 and a degree-6 Taylor polynomial on |r| ≤ ln 2 / 2, scaled by 2ⁿ through the exponent bits.
#[inline(always)]
pub(crate) fn exp_neg(x: f32x8) -> f32x8 {
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // 1.5 · 2²³: adding it rounds to the nearest integer n, which the sum's low mantissa bits then hold.
    const ROUND: f32 = 12_582_912.0;
    let s = f32x8::splat;
    let x = x.max(s(-87.0)).min(s(0.0));
    let shifted = x * s(std::f32::consts::LOG2_E) + s(ROUND);
    let n = shifted - s(ROUND);
    let r = (x - n * s(LN2_HI)) - n * s(LN2_LO);
    let mut p = s(1.0 / 720.0);
    for c in [1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0] {
        p = p * r + s(c);
    }
    let n_int = shifted.to_bits().cast_signed() - i32x8::splat(ROUND.to_bits() as i32);
    f32x8::from_bits((p.to_bits().cast_signed() + (n_int << 23u32)).cast_unsigned())
}

/// A tile's running blend, `[row][half row]`.
pub(crate) struct Tile {
    t: [[f32x8; H]; T],
    r: [[f32x8; H]; T],
    g: [[f32x8; H]; T],
    b: [[f32x8; H]; T],
    depth: [[f32x8; H]; T],
    median: [[f32x8; H]; T],
    /// Mask, all ones while a pixel blends: cleared once its transmittance would fall below [`T_MIN`], and for
    /// pixels outside the image.
    live: [[f32x8; H]; T],
    /// The mesh layer's camera z, +∞ where no mesh is.
    mesh_z: [[f32x8; H]; T],
    /// One past the list position of the last splat blended (0: none), what the backward walks back from.
    last: [[f32x8; H]; T],
}

/// Where a tile lies in its image: top-left pixel and the size inside the image.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TileRect {
    pub(crate) x0: u32,
    pub(crate) y0: u32,
    pub(crate) width: usize,
    pub(crate) height: usize,
}

impl Tile {
    fn new(rect: TileRect, mesh: Option<&[Option<MeshSample>]>, image_width: usize) -> Self {
        let zero = f32x8::splat(0.0);
        let mut tile = Self {
            t: [[f32x8::splat(1.0); H]; T],
            r: [[zero; H]; T],
            g: [[zero; H]; T],
            b: [[zero; H]; T],
            depth: [[zero; H]; T],
            median: [[zero; H]; T],
            live: [[zero; H]; T],
            mesh_z: [[f32x8::splat(f32::INFINITY); H]; T],
            last: [[zero; H]; T],
        };
        let all_ones = f32::from_bits(u32::MAX);
        for j in 0..rect.height {
            for h in 0..H {
                let mut live = [0.0f32; L];
                let mut mesh_z = [f32::INFINITY; L];
                for (l, (live, z)) in live.iter_mut().zip(&mut mesh_z).enumerate() {
                    let i = h * L + l;
                    if i < rect.width {
                        *live = all_ones;
                        if let Some(m) = mesh.and_then(|m| m[pixel(rect, j, i, image_width)]) {
                            *z = m.z;
                        }
                    }
                }
                tile.live[j][h] = f32x8::new(live);
                tile.mesh_z[j][h] = f32x8::new(mesh_z);
            }
        }
        tile
    }

    /// One splat over row `j`, whose pixel centres lie `dy = mean.y − (y + ½)` from the splat's centre (the
    /// reference's sign); `ax = a·dx·dx`, `bx = b·dx` for the row's columns.
    /// Returns the pixels blended when `COUNT` (else 0).
    /// `after`: one past the splat's list position.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn blend_row<const COUNT: bool>(
        &mut self,
        j: usize,
        sp: &Splat2d,
        ax: &[f32x8; H],
        bx: &[f32x8; H],
        dy: f32,
        after: f32x8,
    ) -> u32 {
        let mut blended = 0;
        let s = f32x8::splat;
        let (zero, half) = (s(0.0), s(0.5));
        let cy = s(sp.conic.z * dy * dy);
        let (dy, depth) = (s(dy), s(sp.depth));
        let (cr, cg, cb) = (s(sp.colour.x), s(sp.colour.y), s(sp.colour.z));
        for h in 0..H {
            let power = s(-0.5) * (ax[h] + cy) - bx[h] * dy;
            let alpha = (s(sp.opacity) * exp_neg(power)).min(s(ALPHA_MAX));
            let t = self.t[j][h];
            // Behind the mesh: the pixel is done (the reference's test, before the alpha's).
            let live = self.live[j][h] & depth.simd_le(self.mesh_z[j][h]);
            let hit = live & power.simd_le(zero) & alpha.simd_ge(s(ALPHA_MIN));
            let next = t * (s(1.0) - alpha);
            let stop = hit & next.simd_lt(s(T_MIN));
            let blend = stop.select(zero, hit);
            self.live[j][h] = stop.select(zero, live);
            // The mask's bits keep alpha·T where the pixel blends and give +0 elsewhere.
            let w = (alpha * t) & blend;
            self.r[j][h] += cr * w;
            self.g[j][h] += cg * w;
            self.b[j][h] += cb * w;
            self.depth[j][h] += depth * w;
            let crossed = blend & t.simd_ge(half) & next.simd_lt(half);
            self.median[j][h] = crossed.select(depth, self.median[j][h]);
            self.t[j][h] = blend.select(next, t);
            self.last[j][h] = blend.select(after, self.last[j][h]);
            if COUNT {
                blended += blend.to_bitmask().count_ones();
            }
        }
        blended
    }

    fn any_live(&self) -> bool {
        self.live
            .iter()
            .flatten()
            .fold(f32x8::splat(0.0), |a, &l| a | l)
            .any()
    }

    /// Transmittance left and one past the last list position blended at pixel `(j, i)`.
    pub(crate) fn t_and_last(&self, j: usize, i: usize) -> (f32, u32) {
        let (h, l) = (i / L, i % L);
        (
            self.t[j][h].as_array()[l],
            self.last[j][h].as_array()[l] as u32,
        )
    }

    /// Pixel `(j, i)` of the blend.
    fn blended(&self, j: usize, i: usize) -> Blended {
        let (h, l) = (i / L, i % L);
        let at = |v: &[[f32x8; H]; T]| v[j][h].as_array()[l];
        Blended {
            rgb: Vec3::new(at(&self.r), at(&self.g), at(&self.b)),
            depth: at(&self.depth),
            t: at(&self.t),
            median: at(&self.median),
        }
    }
}

/// Lane offsets 0..8 within a vector.
const LANES: f32x8 = f32x8::new([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);

/// Index in the image of row `j`, column `i` of the tile at `rect`.
#[inline]
fn pixel(rect: TileRect, j: usize, i: usize, image_width: usize) -> usize {
    (rect.y0 as usize + j) * image_width + rect.x0 as usize + i
}

/// Work a tile's blend did: splat rows evaluated (16 pixels each) and splat-pixel blends (alpha past the cut, the
/// pixel still live).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Work {
    pub(crate) rows: u64,
    pub(crate) blends: u64,
}

/// Blend the splats `list` (indices into `splats`, front to back) over the tile at `rect` of a `image_width`-wide
/// image, stopping at the mesh layer when given, and stop early once every pixel is done. With `COUNT`, the work is
/// counted (the benchmark's figures; zero otherwise).
pub(crate) fn blend_tile<const COUNT: bool>(
    splats: &[Splat2d],
    list: &[u32],
    rect: TileRect,
    mesh: Option<&[Option<MeshSample>]>,
    image_width: usize,
) -> (Tile, Work) {
    let mut tile = Tile::new(rect, mesh, image_width);
    let mut work = Work::default();
    let yc = rect.y0 as f32 + 0.5;
    for (n, &k) in list.iter().enumerate() {
        if n % 8 == 0 && n > 0 && !tile.any_live() {
            break;
        }
        let sp = &splats[k as usize];
        let Some((top, bottom)) = reach_rows(sp, rect) else {
            continue;
        };
        let after = f32x8::splat((n + 1) as f32);
        let (ax, bx) = column_terms(sp, rect);
        for j in top..=bottom {
            let dy = sp.mean.y - (yc + j as f32);
            let blended = tile.blend_row::<COUNT>(j, sp, &ax, &bx, dy, after);
            if COUNT {
                work.rows += 1;
                work.blends += blended as u64;
            }
        }
    }
    (tile, work)
}

/// The rows `top..=bottom` of the tile at `rect` within the splat's reach, or None.
#[inline(always)]
pub(crate) fn reach_rows(sp: &Splat2d, rect: TileRect) -> Option<(usize, usize)> {
    let yc = rect.y0 as f32 + 0.5;
    let top = (sp.mean.y - sp.reach_y - yc).ceil().max(0.0) as usize;
    let bottom = (sp.mean.y + sp.reach_y - yc).floor();
    if bottom < 0.0 {
        return None;
    }
    Some((top, (bottom as usize).min(rect.height.saturating_sub(1))))
}

/// Per half row of the tile at `rect`: `dx = mean.x − (x + ½)` at each column, `a·dx·dx` and `b·dx` (the
/// reference's order of operations).
#[inline(always)]
pub(crate) fn column_terms(sp: &Splat2d, rect: TileRect) -> ([f32x8; H], [f32x8; H]) {
    let xc = rect.x0 as f32 + 0.5;
    let mut ax = [f32x8::splat(0.0); H];
    let mut bx = [f32x8::splat(0.0); H];
    for h in 0..H {
        let dx = column_dx(sp, xc, h);
        ax[h] = f32x8::splat(sp.conic.x) * dx * dx;
        bx[h] = f32x8::splat(sp.conic.y) * dx;
    }
    (ax, bx)
}

/// `mean.x − (x + ½)` over half row `h` of a tile whose first pixel centre is `xc` (centres exact in f32).
#[inline(always)]
pub(crate) fn column_dx(sp: &Splat2d, xc: f32, h: usize) -> f32x8 {
    f32x8::splat(sp.mean.x) - (f32x8::splat(xc + (h * L) as f32) + LANES)
}

/// Per-pixel outputs of a horizontal band of tiles (rows `TILE` high, the image's width), row-major.
pub(crate) struct Band<'a> {
    pub(crate) rgb: &'a mut [Vec3],
    pub(crate) alpha: &'a mut [f32],
    pub(crate) depth: &'a mut [f32],
    pub(crate) median: &'a mut [f32],
    /// For a render the backward will follow: each pixel's transmittance left and one past the last list
    /// position blended.
    pub(crate) aux: Option<(&'a mut [f32], &'a mut [u32])>,
}

/// Write a blended tile into its band (rows from the band's top), resolving mesh and background per pixel.
pub(crate) fn write_tile(
    tile: &Tile,
    rect: TileRect,
    mesh: Option<&[Option<MeshSample>]>,
    background: Vec3,
    image_width: usize,
    band: &mut Band,
) {
    for j in 0..rect.height {
        for i in 0..rect.width {
            let k = j * image_width + rect.x0 as usize + i;
            let m = mesh.and_then(|m| m[pixel(rect, j, i, image_width)]);
            (band.rgb[k], band.alpha[k], band.depth[k], band.median[k]) =
                resolve(tile.blended(j, i), m, background);
            if let Some((t, last)) = band.aux.as_mut() {
                (t[k], last[k]) = tile.t_and_last(j, i);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_polynomial_exp_matches_the_library_exp() {
        let mut worst = 0.0f64;
        let exp = |x: f32| exp_neg(f32x8::splat(x)).as_array()[0];
        for k in 0..=200_000 {
            let x = -30.0 * k as f32 / 200_000.0;
            let (got, want) = (exp(x) as f64, (x as f64).exp());
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst < 3e-7, "worst relative error {worst}");
        assert_eq!(exp(0.0), 1.0);
        assert!(exp(-1e6) < 1e-37);
        assert_eq!(exp(1.0), 1.0, "positive inputs are clamped to 0");
        let lanes = exp_neg(f32x8::new([0.0, -1.0, -2.0, -3.0, -4.0, -5.0, -6.0, -7.0]));
        for (l, v) in lanes.as_array().iter().enumerate() {
            assert!(
                (*v as f64 / (-(l as f64)).exp() - 1.0).abs() < 3e-7,
                "lane {l}"
            );
        }
    }
}
