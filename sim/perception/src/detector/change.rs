//! The `change` detector: a pixel has changed when its largest channel difference against the prior map (the
//! empty site rendered from the same pose with the same fog) exceeds the threshold; changed pixels form blobs.
//! The simulator knows that background exactly, so this is what a perfect change detector would see: an upper
//! bound on what a real detector can do, not an estimate of it.

use super::{Blob, Detector, DetectorError, FrameInput};
use crate::detect::{blobs, changed};

pub struct ChangeDetector {
    threshold: f32,
}

impl ChangeDetector {
    pub fn new(threshold: f32) -> Self {
        Self { threshold }
    }
}

impl Detector for ChangeDetector {
    fn name(&self) -> String {
        "change".into()
    }

    fn uses_prior(&self) -> bool {
        true
    }

    fn detect(&mut self, frames: &[FrameInput<'_>]) -> Result<Vec<Vec<Blob>>, DetectorError> {
        frames
            .iter()
            .map(|f| {
                let prior = f.prior.ok_or_else(|| DetectorError::Failed {
                    detector: self.name(),
                    t: f.t,
                    message: "no prior map was rendered".into(),
                })?;
                let mask = changed(f.rgb, prior, self.threshold);
                Ok(blobs(&mask, f.camera.width as usize, f.distance))
            })
            .collect()
    }
}
