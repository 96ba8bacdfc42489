//! An exported model scored on a dataset: the frames run through the same `onnx:` detector (tract, the score
//! threshold, NMS) that camera perception flies, then COCO's AP over every box and per band of box area and of
//! distance, class-agnostic (friends and foes look alike by design: telling them apart is the links' job).

use std::path::Path;

use glam::Vec3;
use perception::FrameInput;
use perception::detector::onnx::OnnxDetector;
use serde::Serialize;
use splat_render::Camera;
use swarm::perception::OnnxConfig;

use crate::coco::{Ap, Found, ImageBoxes, Truth, average_precision};
use crate::data::Dataset;
use crate::error::DetError;

/// Scores below this are not kept for AP (pycocotools' usual floor); the curve needs the low ones.
pub const AP_CONFIDENCE: f32 = 0.001;
/// COCO's `maxDets` for AP.
pub const MAX_DETS: usize = 100;
/// Frames per tract batch (the scenario's twenty cameras).
const BATCH: usize = 20;

/// What a [`Band`] ranges over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BandBy {
    /// The box's area (px²).
    Area,
    /// The distance to the aircraft (metres).
    Distance,
}

/// A range boxes are scored over: of area (px²) or of distance (metres), `[lo, hi)`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Band {
    pub name: &'static str,
    pub by: BandBy,
    pub lo: f32,
    pub hi: f32,
}

/// The ranges reported: all boxes, the headline (at least 16 px²), areas, distances.
pub const BANDS: [Band; 10] = [
    Band {
        name: "all",
        by: BandBy::Area,
        lo: 0.0,
        hi: f32::INFINITY,
    },
    Band {
        name: ">=16px2",
        by: BandBy::Area,
        lo: 16.0,
        hi: f32::INFINITY,
    },
    Band {
        name: "<4px2",
        by: BandBy::Area,
        lo: 0.0,
        hi: 4.0,
    },
    Band {
        name: "4-16px2",
        by: BandBy::Area,
        lo: 4.0,
        hi: 16.0,
    },
    Band {
        name: "16-64px2",
        by: BandBy::Area,
        lo: 16.0,
        hi: 64.0,
    },
    Band {
        name: ">=64px2",
        by: BandBy::Area,
        lo: 64.0,
        hi: f32::INFINITY,
    },
    Band {
        name: "0-10m",
        by: BandBy::Distance,
        lo: 0.0,
        hi: 10.0,
    },
    Band {
        name: "10-20m",
        by: BandBy::Distance,
        lo: 10.0,
        hi: 20.0,
    },
    Band {
        name: "20-40m",
        by: BandBy::Distance,
        lo: 20.0,
        hi: 40.0,
    },
    Band {
        name: ">=40m",
        by: BandBy::Distance,
        lo: 40.0,
        hi: f32::INFINITY,
    },
];

/// One detection, COCO results layout (`category_id` 1: aircraft), with the depth under its centre.
#[derive(Debug, Clone, Serialize)]
pub struct Detection {
    pub image_id: u64,
    pub category_id: u32,
    pub bbox: [f32; 4],
    pub score: f32,
    /// The rendered depth at the box centre (metres; infinite for the sky).
    pub distance_m: f32,
}

/// One band's result.
#[derive(Debug, Clone, Serialize)]
pub struct BandResult {
    pub band: Band,
    /// mAP@0.5 and mAP@[.5:.95] (`null` when the band holds no box).
    pub ap50: Option<f64>,
    pub ap: Option<f64>,
    pub truths: usize,
    /// Precision and recall at IoU 0.5 of the boxes scoring at least the loop's confidence.
    pub precision: Option<f64>,
    pub recall: Option<f64>,
    #[serde(skip)]
    pub curve: Ap,
}

pub struct Evaluation {
    pub bands: Vec<BandResult>,
    /// The threshold of the precision/recall point.
    pub confidence: f32,
    pub detections: Vec<Detection>,
    pub frames: usize,
    /// Detector frames per second (tract, batches of 20, both cores).
    pub frames_per_second: f64,
}

fn in_band(b: &Band, area: f32, distance: f32) -> bool {
    let v = match b.by {
        BandBy::Area => area,
        BandBy::Distance => distance,
    };
    v >= b.lo && v < b.hi
}

/// Run the model at `model` over `data`; `confidence` is the loop's threshold for the precision/recall point
/// (`None`: the model's own, as `onnx:` would fly it).
pub fn evaluate(
    model: &Path,
    data: &Dataset,
    confidence: Option<f32>,
    mut progress: impl FnMut(usize),
) -> Result<Evaluation, DetError> {
    let mut det = OnnxDetector::load_for(
        model,
        &OnnxConfig::default(),
        Some((data.width, data.height)),
    )?;
    let confidence = confidence.unwrap_or(det.confidence());
    det.set_confidence(AP_CONFIDENCE);
    // Only its size matters to a box detector.
    let camera = Camera::look_at(
        Vec3::ZERO,
        Vec3::X,
        Vec3::Z,
        splat_render::Intrinsics::from_fov(data.width, data.height, 90.0),
    )
    .expect("a valid pose");
    let mut detections = Vec::new();
    let mut seconds = 0.0;
    for (k, chunk) in data.frames.chunks(BATCH).enumerate() {
        let rgb: Vec<Vec<Vec3>> = chunk
            .iter()
            .map(|f| {
                f.rgb
                    .chunks_exact(3)
                    .map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) / 255.0)
                    .collect()
            })
            .collect();
        let n = (data.width * data.height) as usize;
        let dist: Vec<Vec<f32>> = chunk
            .iter()
            .map(|f| {
                f.distances(data.depth_units_m)
                    .unwrap_or_else(|| vec![0.0; n])
            })
            .collect();
        let inputs: Vec<FrameInput<'_>> = chunk
            .iter()
            .enumerate()
            .map(|(i, _)| FrameInput {
                uav: i,
                t: 0.0,
                camera: &camera,
                rgb: &rgb[i],
                distance: &dist[i],
                prior: None,
            })
            .collect();
        let t0 = std::time::Instant::now();
        let boxes = det.boxes(&inputs)?;
        seconds += t0.elapsed().as_secs_f64();
        for ((f, bs), d) in chunk.iter().zip(boxes).zip(&dist) {
            for b in bs {
                let (cx, cy) = (0.5 * (b.x0 + b.x1), 0.5 * (b.y0 + b.y1));
                let (px, py) = (
                    (cx.floor().max(0.0) as u32).min(data.width - 1),
                    (cy.floor().max(0.0) as u32).min(data.height - 1),
                );
                let depth = d[(py * data.width + px) as usize];
                detections.push(Detection {
                    image_id: f.id,
                    category_id: 1,
                    bbox: [b.x0, b.y0, b.x1 - b.x0, b.y1 - b.y0],
                    score: b.score,
                    distance_m: if depth > 0.0 { depth } else { f32::INFINITY },
                });
            }
        }
        progress((k + 1) * BATCH);
    }
    let bands = BANDS
        .iter()
        .map(|band| score_band(band, data, &detections, confidence))
        .collect();
    Ok(Evaluation {
        bands,
        confidence,
        frames: data.frames.len(),
        frames_per_second: if seconds > 0.0 {
            data.frames.len() as f64 / seconds
        } else {
            0.0
        },
        detections,
    })
}

/// COCO AP of `detections` against `data` over one band, and the precision/recall point at `confidence`.
pub fn score_band(
    band: &Band,
    data: &Dataset,
    detections: &[Detection],
    confidence: f32,
) -> BandResult {
    let mut per_image: std::collections::HashMap<u64, Vec<&Detection>> =
        std::collections::HashMap::new();
    for d in detections {
        per_image.entry(d.image_id).or_default().push(d);
    }
    let by_image = |min_score: f32| -> Vec<ImageBoxes> {
        data.frames
            .iter()
            .map(|f| ImageBoxes {
                truths: f
                    .boxes
                    .iter()
                    .map(|g| Truth {
                        bbox: g.bbox,
                        ignore: !in_band(band, g.area, g.distance_m),
                    })
                    .collect(),
                found: per_image
                    .get(&f.id)
                    .into_iter()
                    .flatten()
                    .filter(|d| d.score >= min_score)
                    .map(|d| Found {
                        bbox: d.bbox,
                        score: d.score,
                        outside: !in_band(band, d.bbox[2] * d.bbox[3], d.distance_m),
                    })
                    .collect(),
            })
            .collect()
    };
    let curve = average_precision(&by_image(AP_CONFIDENCE), MAX_DETS);
    let at = crate::coco::precision_recall_at_50(&by_image(confidence));
    BandResult {
        band: *band,
        ap50: curve.ap50(),
        ap: curve.ap(),
        truths: curve.truths,
        precision: at.map(|a| a.0),
        recall: at.map(|a| a.1),
        curve,
    }
}
