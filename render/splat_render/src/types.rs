//! The core types and constants of the rasteriser, shared by the GPU passes and the CPU references (which import
//! this module and nothing of the GPU path): render settings, the output [`Frame`], the tile size and the hard
//! cuts of the blending (`shared/design/splatting.md` §3). The WGSL passes get the same constants from
//! [`wgsl_constants`], prepended to every shader, so no number is written twice.

use glam::{Vec2, Vec3};

use crate::camera::Camera;

/// Largest image side either render path accepts, pixels (the GPU path also keeps to its adapter's texture limit).
pub const MAX_SIDE: u32 = 1 << 14;
/// Side of a square screen tile in pixels.
pub const TILE: u32 = 16;
/// Largest alpha one splat contributes at a pixel.
pub const ALPHA_MAX: f32 = 0.99;
/// Alphas below this are skipped.
pub const ALPHA_MIN: f32 = 1.0 / 255.0;
/// A pixel stops blending before its transmittance would fall below this.
pub const T_MIN: f32 = 1e-4;
/// The projection Jacobian is evaluated with x/z and y/z clamped to this many times tan(FoV / 2).
pub const TAN_CLAMP: f32 = 1.3;
/// Splats reach this many standard deviations (the radius of the screen-space square they cover).
pub const SIGMAS: f32 = 3.0;
/// Floor of the discriminant in the larger eigenvalue of the 2-D covariance (keeps the radius finite).
pub const EIGEN_FLOOR: f32 = 0.1;
/// Mesh shading: this share of the colour is ambient, the rest follows the cosine between face normal and viewing
/// ray (a head light, two-sided).
pub const MESH_AMBIENT: f32 = 0.35;

/// The constants above as WGSL declarations (the head of every splat shader).
pub fn wgsl_constants() -> String {
    format!(
        "// Generated from render/splat_render/src/types.rs: do not edit here.\n\
         const TILE: u32 = {TILE}u;\n\
         const ALPHA_MAX: f32 = {ALPHA_MAX:?};\n\
         const ALPHA_MIN: f32 = {ALPHA_MIN:?};\n\
         const T_MIN: f32 = {T_MIN:?};\n\
         const TAN_CLAMP: f32 = {TAN_CLAMP:?};\n\
         const SIGMAS: f32 = {SIGMAS:?};\n\
         const EIGEN_FLOOR: f32 = {EIGEN_FLOOR:?};\n\
         const MESH_AMBIENT: f32 = {MESH_AMBIENT:?};\n"
    )
}

/// Tiles across and down an image.
pub fn tiles(width: u32, height: u32) -> (u32, u32) {
    (width.div_ceil(TILE), height.div_ceil(TILE))
}

/// Tile rectangle `[x0, y0, x1, y1)` covered by the box of half-size `extent` around `mean2d` (pixels), in an
/// image of `tiles` tiles (`tile_box` in `common.wgsl`).
pub fn tile_box(mean2d: Vec2, extent: Vec2, tiles: (u32, u32)) -> [u32; 4] {
    let t = TILE as f32;
    let n = Vec2::new(tiles.0 as f32, tiles.1 as f32);
    let lo = ((mean2d - extent) / t).floor().clamp(Vec2::ZERO, n);
    let hi = ((mean2d + extent) / t).ceil().clamp(Vec2::ZERO, n);
    [lo.x as u32, lo.y as u32, hi.x as u32, hi.y as u32]
}

/// Half-size (x, y) in pixels of the bounding box of the ellipse where a splat of conic `(a, b, c)` and `opacity`
/// can reach [`ALPHA_MIN`] (`dᵀ conic d ≤ 2 ln(opacity / ALPHA_MIN)`), widened by 1 % + 0.01 px against rounding:
/// outside it the splat's alpha is below the cut.
pub fn alpha_extent(conic: Vec3, opacity: f32) -> Vec2 {
    let q = 2.0 * (opacity / ALPHA_MIN).max(1.0).ln();
    let det = conic.x * conic.z - conic.y * conic.y;
    (q * Vec2::new(conic.z, conic.x) / det).map(f32::sqrt) * 1.01 + Vec2::splat(0.01)
}

/// Tiles a projected splat (centre, radius, conic `(a, b, c)`, opacity) is listed in: those its 3σ square touches,
/// cut to the bounding box of the ellipse where its alpha can reach [`ALPHA_MIN`]
/// (`dᵀ conic d ≤ 2 ln(opacity / ALPHA_MIN)`, widened by 1 % + 0.01 px against rounding): the dropped tiles hold no
/// pixel the splat changes. `splat_tile_rect` in `common.wgsl` is the same formula.
pub fn splat_tile_rect(
    mean2d: Vec2,
    radius: f32,
    conic: Vec3,
    opacity: f32,
    tiles: (u32, u32),
) -> [u32; 4] {
    let square = tile_box(mean2d, Vec2::splat(radius), tiles);
    let ellipse = tile_box(mean2d, alpha_extent(conic, opacity), tiles);
    let (x0, y0) = (square[0].max(ellipse[0]), square[1].max(ellipse[1]));
    [
        x0,
        y0,
        square[2].min(ellipse[2]).max(x0),
        square[3].min(ellipse[3]).max(y0),
    ]
}

/// Pixel rectangle `[x0, y0, x1, y1)` of the tiles [`splat_tile_rect`] lists a splat in, in a `width` x `height`
/// image: the pixels it is evaluated at.
pub fn pixel_rect(
    mean2d: Vec2,
    radius: f32,
    conic: Vec3,
    opacity: f32,
    width: u32,
    height: u32,
) -> [usize; 4] {
    let [tx0, ty0, tx1, ty1] =
        splat_tile_rect(mean2d, radius, conic, opacity, tiles(width, height));
    let t = TILE as usize;
    [
        tx0 as usize * t,
        ty0 as usize * t,
        (tx1 as usize * t).min(width as usize),
        (ty1 as usize * t).min(height as usize),
    ]
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    pub near: f32,
    pub far: f32,
    pub background: Vec3,
    /// Variance added to the 2-D covariance (anti-aliasing low-pass), pixels².
    pub low_pass: f32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            near: 0.01,
            far: 1e10,
            background: Vec3::ZERO,
            low_pass: 0.3,
        }
    }
}

/// One rendered camera: row-major pixels, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<Vec3>,
    pub alpha: Vec<f32>,
    /// Expected camera-space depth `Σ α T z / (1 − T)` (0 where nothing was hit). With a mesh layer the mesh is an
    /// opaque last layer: `Σ α T z + T z_mesh`.
    pub depth: Vec<f32>,
    /// Median depth: the camera z of the splat (or mesh) at which the accumulated opacity first reaches ½; 0 where it
    /// never does.
    pub depth_median: Vec<f32>,
}

impl Frame {
    /// Depth as distance from the camera centre (AirSim `DepthPerspective`) from camera-z depth (`DepthPlanar`).
    pub fn perspective_depth(&self, cam: &Camera, planar: &[f32]) -> Vec<f32> {
        (0..self.height)
            .flat_map(|j| (0..self.width).map(move |i| (i, j)))
            .zip(planar)
            .map(|((i, j), z)| {
                let x = (i as f32 + 0.5 - cam.cx) / cam.fx;
                let y = (j as f32 + 0.5 - cam.cy) / cam.fy;
                z * (x * x + y * y + 1.0).sqrt()
            })
            .collect()
    }

    /// 8-bit sRGB-less RGB bytes (values clamped to 0..1), row-major, top row first.
    pub fn rgb8(&self) -> Vec<u8> {
        self.rgb
            .iter()
            .flat_map(|c| {
                c.to_array()
                    .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            })
            .collect()
    }
}

/// What an opaque mesh leaves at one pixel: its shaded colour and camera z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshSample {
    pub colour: Vec3,
    pub z: f32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tile_counts_round_up() {
        assert_eq!(tiles(256, 144), (16, 9));
        assert_eq!(tiles(1920, 1080), (120, 68));
        assert_eq!(tiles(1, 1), (1, 1));
    }

    #[test]
    fn a_splat_is_listed_only_where_it_can_reach_the_alpha_cut() {
        let tiles = tiles(160, 160);
        // Isotropic 2 px sigma, opaque: the 3-sigma square (radius 6) at the tile centre spans one tile.
        let conic = Vec3::new(0.25, 0.0, 0.25);
        assert_eq!(
            splat_tile_rect(Vec2::new(72.0, 72.0), 6.0, conic, 0.99, tiles),
            [4, 4, 5, 5]
        );
        // Elongated along x (sigma 8 px x 1 px), radius 24: the square spans 3 x 3 tiles, the alpha ellipse only
        // its middle row (and, opaque, reaches past 3 sigma in x, where the square still bounds it).
        let conic = Vec3::new(1.0 / 64.0, 0.0, 1.0);
        assert_eq!(
            splat_tile_rect(Vec2::new(72.0, 72.0), 24.0, conic, 0.99, tiles),
            [3, 4, 6, 5]
        );
        // Faint (alpha never reaches 1/255): only the tile under its centre is left of the 3 x 3.
        assert_eq!(
            splat_tile_rect(Vec2::new(72.0, 72.0), 24.0, conic, 0.001, tiles),
            [4, 4, 5, 5]
        );
    }
}
