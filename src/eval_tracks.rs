//! `swarmtwin eval-tracks TRACKS.json`: the tracking metrics (HOTA, DetA, AssA, MOTA, IDF1, ID switches,
//! fragmentations; TrackEval's definitions, `swarm::track_metrics`) of a sequence: a run's `tracks.json`, or your
//! own tracker's output in the same format. Prints the scores as one JSON object.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// A sequence: `{"match_distance_m": D, "frames": [{"t": s, "gt": [[id, [x, y, z]], ...], "tracks": [...]}]}`
    /// (scene ENU metres), as every run writes it to RUN_DIR/tracks.json.
    pub tracks: PathBuf,
    /// The similarity's d_max instead of the file's (metres; a true position and an estimate half as far apart
    /// match at CLEAR's and IDF1's 0.5).
    #[arg(long)]
    pub match_distance: Option<f64>,
}

/// The scores of the sequence in `a.tracks`.
pub fn scores(a: &Args) -> Result<swarm::track_metrics::TrackingScores> {
    let text = std::fs::read_to_string(&a.tracks)
        .with_context(|| format!("cannot read {}", a.tracks.display()))?;
    let mut seq: swarm::track_metrics::Sequence = serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not a tracking sequence (a run's tracks.json: match_distance_m and frames of gt and tracks)",
            a.tracks.display()
        )
    })?;
    if let Some(d) = a.match_distance {
        seq.match_distance_m = d;
    }
    if !(seq.match_distance_m.is_finite() && seq.match_distance_m > 0.0) {
        bail!(
            "{}: match_distance_m = {} must be a positive distance in metres (or give --match-distance)",
            a.tracks.display(),
            seq.match_distance_m
        );
    }
    let bad = seq.frames.iter().position(|f| {
        f.gt.iter()
            .chain(&f.tracks)
            .any(|(_, p)| p.iter().any(|x| !x.is_finite()))
    });
    if let Some(k) = bad {
        bail!(
            "{}: frame {k} has a position that is not a finite number",
            a.tracks.display()
        );
    }
    for (k, f) in seq.frames.iter().enumerate() {
        for (what, list) in [("gt", &f.gt), ("tracks", &f.tracks)] {
            let mut ids: Vec<usize> = list.iter().map(|(i, _)| *i).collect();
            ids.sort_unstable();
            if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
                bail!(
                    "{}: frame {k} ({}) lists {what} id {} twice: an id stands for one object in a frame",
                    a.tracks.display(),
                    f.t,
                    w[0]
                );
            }
        }
    }
    Ok(swarm::track_metrics::score(&seq))
}

pub fn run(a: Args) -> Result<()> {
    println!("{}", serde_json::to_string(&scores(&a)?)?);
    Ok(())
}
