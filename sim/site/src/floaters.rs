//! Floaters: splats the trainer left in free air over the site. With a few views, Gaussian splatting explains
//! some of each photo with blobs between the cameras and the ground; from the photos' own viewpoints they are
//! invisible, but a UAV flying at a tenth of the survey's height sees them as grey smudges at its own altitude, and
//! a motion detector takes their parallax for movers (`validate`'s `egomotion` runs: most false foe sightings within
//! 10 m were floaters, and every false fission came from them). The collision mesh does not have them: it keeps a
//! surface only where several views agree. So a splat whose centre lies more than `clearance` above the highest top
//! surface of the heightfield around it is a floater. Splats outside the heightfield's grid (the far shore, the
//! horizon), or over cells the mesh does not cover, are kept: nothing is known there.

use glam::Vec3;

use crate::heightfield::Heightfield;

/// Which of `means` are floaters over `hf` (more than `clearance` above the known top surface around them).
pub fn floaters(hf: &Heightfield, means: &[Vec3], clearance: f32) -> Vec<bool> {
    means
        .iter()
        .map(|&p| hf.height_above_known_top(p).is_some_and(|h| h > clearance))
        .collect()
}
