//! Run keys: what says a finished run folder is the run asked for again (its resolved configuration, the site's
//! and the policy's files, the renderer), so `simulate --seeds` and `validate` reuse it.

use anyhow::Result;

use super::Args;

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of the contents of each file directly in `dir` (those named in `only`, when given), sorted by name,
/// as text: what says a site or a policy folder changed (rewritten with the same bytes is the same).
fn folder_fingerprint(dir: &std::path::Path, only: Option<&[&str]>) -> String {
    let mut rows: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| only.is_none_or(|names| names.iter().any(|n| e.file_name() == *n)))
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .filter_map(|e| {
            let h = site::file_sha256(&e.path())?;
            Some(format!("{} {h}", e.file_name().to_string_lossy()))
        })
        .collect();
    rows.sort();
    rows.join("\n")
}

/// The key of a finished run: SHA-256 of everything that decides its outcome (the resolved config with its seed,
/// perception, camera size and rate, conditions, channel; the scenario's name; the site folder and its files; the
/// policy folder and its files; whether frames are recorded; for camera runs the renderer asked for). A run folder
/// whose `run_key.txt` holds the same key is reused.
pub fn run_key(a: &Args, scenario: &dyn swarm::Scenario) -> Result<String> {
    use sha2::Digest as _;
    let mut h = sha2::Sha256::new();
    h.update(scenario.name().as_bytes());
    h.update(toml::to_string(scenario.config())?.as_bytes());
    if let Some(site) = &a.site {
        h.update(format!("site {}\n", site.display()).as_bytes());
        // What a run reads of the site: its manifest, splats and mesh folder (the reconstruction stage's logs
        // and reports are rewritten by every `validate` call and change nothing).
        let read = [
            "site.toml",
            site::TRAINED_SPLATS,
            site::SITE_SPLATS,
            "splats_init.ply",
            "collision.ply",
            "collision.obj",
            "heightfield.bin",
        ];
        h.update(folder_fingerprint(site, Some(&read)).as_bytes());
        h.update(folder_fingerprint(&site.join("mesh"), Some(&["orthophoto.png"])).as_bytes());
    }
    if let Some(policy) = &a.policy {
        h.update(format!("policy {}\n", policy.display()).as_bytes());
        h.update(folder_fingerprint(policy, None).as_bytes());
    }
    h.update(format!("record {}", a.record_frames).as_bytes());
    if scenario.config().perception.mode == swarm::threats::ThreatSource::Camera {
        // The paths agree to f32 rounding, which can still move a detection across a threshold.
        h.update(format!("renderer {}", a.renderer).as_bytes());
        // A model file's contents decide the detections as much as its path.
        if let Ok(swarm::perception::DetectorSpec::Onnx(p)) =
            scenario.config().perception.detection.detector.parse()
        {
            h.update(format!("model {}\n", site::file_sha256(&p).unwrap_or_default()).as_bytes());
        }
    }
    Ok(hex(&h.finalize()))
}

/// The file in a run folder that holds its [`run_key`].
pub const RUN_KEY_FILE: &str = "run_key.txt";

/// Whether `dir` holds a finished run with `key` (its `metrics.json` and the same key).
pub fn is_finished(dir: &std::path::Path, key: &str) -> bool {
    dir.join("metrics.json").is_file()
        && std::fs::read_to_string(dir.join(RUN_KEY_FILE)).is_ok_and(|k| k.trim() == key)
}
