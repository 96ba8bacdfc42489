//! Camera models and intrinsics (COLMAP's model ids and parameter orders).

use serde::{Deserialize, Serialize};

/// COLMAP camera models, with COLMAP's numeric ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum CameraModel {
    /// f, cx, cy
    SimplePinhole,
    /// fx, fy, cx, cy
    Pinhole,
    /// f, cx, cy, k
    SimpleRadial,
    /// f, cx, cy, k1, k2
    Radial,
    /// fx, fy, cx, cy, k1, k2, p1, p2
    Opencv,
    /// fx, fy, cx, cy, k1, k2, k3, k4
    OpencvFisheye,
    /// fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
    FullOpencv,
    /// fx, fy, cx, cy, omega
    Fov,
    /// f, cx, cy, k
    SimpleRadialFisheye,
    /// f, cx, cy, k1, k2
    RadialFisheye,
    /// fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, sx1, sy1
    ThinPrismFisheye,
}

const ALL: [CameraModel; 11] = [
    CameraModel::SimplePinhole,
    CameraModel::Pinhole,
    CameraModel::SimpleRadial,
    CameraModel::Radial,
    CameraModel::Opencv,
    CameraModel::OpencvFisheye,
    CameraModel::FullOpencv,
    CameraModel::Fov,
    CameraModel::SimpleRadialFisheye,
    CameraModel::RadialFisheye,
    CameraModel::ThinPrismFisheye,
];

impl CameraModel {
    pub fn id(self) -> i32 {
        ALL.iter().position(|m| *m == self).expect("listed") as i32
    }

    pub fn from_id(id: i64) -> Option<Self> {
        usize::try_from(id).ok().and_then(|i| ALL.get(i).copied())
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::SimplePinhole => "SIMPLE_PINHOLE",
            Self::Pinhole => "PINHOLE",
            Self::SimpleRadial => "SIMPLE_RADIAL",
            Self::Radial => "RADIAL",
            Self::Opencv => "OPENCV",
            Self::OpencvFisheye => "OPENCV_FISHEYE",
            Self::FullOpencv => "FULL_OPENCV",
            Self::Fov => "FOV",
            Self::SimpleRadialFisheye => "SIMPLE_RADIAL_FISHEYE",
            Self::RadialFisheye => "RADIAL_FISHEYE",
            Self::ThinPrismFisheye => "THIN_PRISM_FISHEYE",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        ALL.iter().copied().find(|m| m.name() == name)
    }

    pub fn num_params(self) -> usize {
        match self {
            Self::SimplePinhole => 3,
            Self::Pinhole => 4,
            Self::SimpleRadial | Self::SimpleRadialFisheye => 4,
            Self::Radial | Self::RadialFisheye => 5,
            Self::Fov => 5,
            Self::Opencv | Self::OpencvFisheye => 8,
            Self::FullOpencv | Self::ThinPrismFisheye => 12,
        }
    }

    /// Whether the first parameter is a single focal length `f` (else `fx, fy`).
    fn single_focal(self) -> bool {
        matches!(
            self,
            Self::SimplePinhole
                | Self::SimpleRadial
                | Self::Radial
                | Self::SimpleRadialFisheye
                | Self::RadialFisheye
        )
    }
}

/// Pinhole intrinsics in pixels, COLMAP pixel convention (top-left pixel centre at (0.5, 0.5)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pinhole {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

impl Pinhole {
    /// The same camera for an image resized to `width` x `height` pixels.
    pub fn scaled_to(&self, width: u32, height: u32) -> Pinhole {
        let sx = width as f64 / self.width as f64;
        let sy = height as f64 / self.height as f64;
        Pinhole {
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: self.cx * sx,
            cy: self.cy * sy,
            width,
            height,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub id: u32,
    pub model: CameraModel,
    pub width: u64,
    pub height: u64,
    /// Parameters in COLMAP's order for `model`.
    pub params: Vec<f64>,
}

impl Camera {
    /// The pinhole part (focal lengths, principal point); distortion parameters are dropped.
    pub fn pinhole(&self) -> Pinhole {
        let p = &self.params;
        let (fx, fy, cx, cy) = if self.model.single_focal() {
            (p[0], p[0], p[1], p[2])
        } else {
            (p[0], p[1], p[2], p[3])
        };
        Pinhole {
            fx,
            fy,
            cx,
            cy,
            width: self.width as u32,
            height: self.height as u32,
        }
    }

    /// Distortion parameters after the pinhole ones (empty for the pinhole models).
    pub fn distortion(&self) -> &[f64] {
        let skip = if self.model.single_focal() { 3 } else { 4 };
        &self.params[skip.min(self.params.len())..]
    }
}
