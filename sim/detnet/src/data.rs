//! A labelled dataset as `swarmtwin dataset` writes it: `annotations.json` (COCO: images with their condition,
//! boxes with their distance and visibility) beside `images/*.png`. Loaded whole (a 256x144 frame is 110 kB, so
//! 2,000 frames are 220 MB); every problem is an error naming the file and the fix.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::DetError;

/// One labelled box (COCO `[x, y, width, height]` in pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtBox {
    /// The annotation's COCO id.
    pub id: u64,
    pub bbox: [f32; 4],
    /// COCO's `area` (the box's, for these labels).
    pub area: f32,
    /// Distance from the camera (metres).
    pub distance_m: f32,
    /// Fraction of the body in line of sight (0..1).
    pub visibility: f32,
}

/// One frame: its pixels (RGB8, row-major) and boxes.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The image's COCO id.
    pub id: u64,
    pub file: PathBuf,
    /// The depth PNG (ray distance), when the dataset has one.
    pub depth_file: Option<PathBuf>,
    pub condition: String,
    pub rgb: Vec<u8>,
    pub boxes: Vec<GtBox>,
}

#[derive(Debug, Clone)]
pub struct Dataset {
    pub dir: PathBuf,
    pub width: u32,
    pub height: u32,
    /// Metres per step of the depth PNGs.
    pub depth_units_m: f32,
    pub frames: Vec<Frame>,
}

#[derive(Deserialize)]
struct Coco {
    #[serde(default)]
    info: CocoInfo,
    images: Vec<CocoImage>,
    annotations: Vec<CocoAnnotation>,
}

#[derive(Deserialize, Default)]
struct CocoInfo {
    #[serde(default)]
    depth_units_m: Option<f32>,
}

#[derive(Deserialize)]
struct CocoImage {
    id: u64,
    file_name: String,
    width: u32,
    height: u32,
    #[serde(default)]
    depth_file: Option<String>,
    #[serde(default)]
    conditions: Option<String>,
}

#[derive(Deserialize)]
struct CocoAnnotation {
    id: u64,
    image_id: u64,
    bbox: [f32; 4],
    #[serde(default)]
    area: Option<f32>,
    #[serde(default)]
    distance_m: Option<f32>,
    #[serde(default)]
    visibility: Option<f32>,
}

fn bad(path: &Path, message: impl Into<String>) -> DetError {
    DetError::Dataset {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Read the dataset in `dir`.
pub fn load(dir: &Path) -> Result<Dataset, DetError> {
    let ann = dir.join("annotations.json");
    if !ann.is_file() {
        let hint = if dir.join("labels").is_dir() {
            "it has labels/ but no annotations.json (COCO): write it with `swarmtwin dataset SITE -o DIR` (a rerun \
             renders only missing frames)"
        } else {
            "no annotations.json: write a dataset with `swarmtwin dataset SITE -o DIR --frames N`"
        };
        return Err(bad(dir, hint));
    }
    let text = std::fs::read_to_string(&ann).map_err(|e| bad(&ann, e.to_string()))?;
    let coco: Coco = serde_json::from_str(&text)
        .map_err(|e| bad(&ann, format!("is not a COCO annotation file ({e})")))?;
    if coco.images.is_empty() {
        return Err(bad(
            &ann,
            "has no images: the dataset is empty; write frames with `swarmtwin dataset SITE -o DIR --frames N`",
        ));
    }
    let (width, height) = (coco.images[0].width, coco.images[0].height);
    let mut frames = Vec::with_capacity(coco.images.len());
    let mut index = std::collections::HashMap::new();
    for im in &coco.images {
        if (im.width, im.height) != (width, height) {
            return Err(bad(
                &ann,
                format!(
                    "image {} is {}x{} but the first is {width}x{height}: one dataset has one camera size",
                    im.file_name, im.width, im.height
                ),
            ));
        }
        let file = dir.join(&im.file_name);
        let img = match image::open(&file) {
            Ok(i) => i.to_rgb8(),
            Err(image::ImageError::IoError(_)) if !file.exists() => {
                return Err(bad(
                    &file,
                    "is labelled in annotations.json but missing (labels without images): rerun `swarmtwin dataset` \
                     into the same folder, which renders the missing frames",
                ));
            }
            Err(e) => {
                return Err(bad(
                    &file,
                    format!(
                        "cannot be read as an image ({e}): delete it and rerun `swarmtwin dataset`"
                    ),
                ));
            }
        };
        if img.dimensions() != (width, height) {
            return Err(bad(
                &file,
                format!(
                    "is {}x{} but annotations.json says {width}x{height}: delete it and rerun `swarmtwin dataset`",
                    img.width(),
                    img.height()
                ),
            ));
        }
        index.insert(im.id, frames.len());
        frames.push(Frame {
            id: im.id,
            file,
            depth_file: im.depth_file.as_ref().map(|d| dir.join(d)),
            condition: im.conditions.clone().unwrap_or_else(|| "clear".into()),
            rgb: img.into_raw(),
            boxes: Vec::new(),
        });
    }
    for a in &coco.annotations {
        let Some(&k) = index.get(&a.image_id) else {
            return Err(bad(
                &ann,
                format!(
                    "annotation {} names image {} that is not among its images (labels without images)",
                    a.id, a.image_id
                ),
            ));
        };
        if a.bbox.iter().any(|v| !v.is_finite()) || a.bbox[2] < 0.0 || a.bbox[3] < 0.0 {
            return Err(bad(
                &ann,
                format!("annotation {} has the box {:?}", a.id, a.bbox),
            ));
        }
        frames[k].boxes.push(GtBox {
            id: a.id,
            bbox: a.bbox,
            area: a.area.unwrap_or(a.bbox[2] * a.bbox[3]),
            distance_m: a.distance_m.unwrap_or(f32::NAN),
            visibility: a.visibility.unwrap_or(1.0),
        });
    }
    Ok(Dataset {
        dir: dir.to_path_buf(),
        width,
        height,
        depth_units_m: coco.info.depth_units_m.unwrap_or(0.01),
        frames,
    })
}

impl Frame {
    /// The frame as RGB in 0..1, planar `[3, h, w]`.
    pub fn planar(&self, width: u32, height: u32) -> Vec<f32> {
        let n = (width * height) as usize;
        let mut out = vec![0.0f32; 3 * n];
        for (i, px) in self.rgb.chunks_exact(3).enumerate() {
            for c in 0..3 {
                out[c * n + i] = px[c] as f32 / 255.0;
            }
        }
        out
    }

    /// Ray distances from the depth PNG (metres; 0 for the sky), if the frame has one.
    pub fn distances(&self, units_m: f32) -> Option<Vec<f32>> {
        let img = image::open(self.depth_file.as_ref()?).ok()?.to_luma16();
        Some(img.pixels().map(|p| p[0] as f32 * units_m).collect())
    }
}
