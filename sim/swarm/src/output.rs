//! Writing a run folder: `metrics.json` (summary, sorted keys), `timeline.csv`, `trajectories.csv`,
//! `events.json`, `tracks.json` (the tracking metrics' sequence: per step the disturbances and the threat picture
//! within perception range, [`crate::track_metrics::Sequence`]), `config.toml` (the resolved config). Each file is written to a temporary name and renamed.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::SimError;
use crate::run::RunResult;
use crate::scenario::Scenario;

pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    let tmp = path.with_file_name(format!(
        ".tmp-{}",
        path.file_name().and_then(|s| s.to_str()).unwrap_or("out")
    ));
    std::fs::write(&tmp, bytes).map_err(|source| SimError::Write {
        path: tmp.clone(),
        source,
    })?;
    std::fs::rename(&tmp, path).map_err(|source| SimError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// The summary as a JSON object with sorted keys (scenario extras merged in).
pub fn summary_json(scenario: &dyn Scenario, r: &RunResult) -> serde_json::Value {
    let mut v = serde_json::to_value(&r.summary).expect("serialisable");
    let obj = v.as_object_mut().expect("struct");
    for (k, x) in &r.extra {
        obj.insert(k.clone(), x.clone());
    }
    obj.insert("scenario".into(), scenario.name().into());
    obj.insert("seed".into(), scenario.config().seed.into());
    obj.insert("guidance".into(), r.world.guidance.name().into());
    obj.insert("site".into(), r.world.obstacles.describe().into());
    let sorted: std::collections::BTreeMap<String, serde_json::Value> =
        obj.clone().into_iter().collect();
    serde_json::to_value(sorted).expect("serialisable")
}

/// The names of the numeric metrics a run of `scenario` writes to `metrics.json` (sorted): what acceptance
/// checks and sweeps may name. Known before flying: the summary of the scenario's initial world.
pub fn metric_names(scenario: &dyn Scenario) -> Vec<String> {
    let world = scenario.make_world(std::sync::Arc::new(site::GroundPlane::default()));
    let mut v =
        serde_json::to_value(crate::metrics::Summary::from_run(&world, &[])).expect("serialisable");
    let obj = v.as_object_mut().expect("struct");
    obj.extend(scenario.extra_summary(&world));
    let mut names: Vec<String> = obj
        .iter()
        // Unset options (fission/fusion times) are numbers in a finished run.
        .filter(|(_, x)| x.is_number() || x.is_null() || x.is_boolean())
        .map(|(k, _)| k.clone())
        .collect();
    names.sort();
    names
}

pub fn write_run(dir: &Path, scenario: &dyn Scenario, r: &RunResult) -> Result<(), SimError> {
    std::fs::create_dir_all(dir).map_err(|source| SimError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut tl = String::from(crate::metrics::StepMetrics::HEADER);
    tl.push('\n');
    for m in &r.timeline {
        tl.push_str(&m.csv_row());
        tl.push('\n');
    }
    write_atomic(&dir.join("timeline.csv"), tl.as_bytes())?;
    let mut tr = String::from("t,kind,id,group,x,y,z,vx,vy,vz\n");
    for row in &r.trajectories {
        let _ = writeln!(
            tr,
            "{:.3},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
            row.t,
            row.kind,
            row.id,
            row.group,
            row.p[0],
            row.p[1],
            row.p[2],
            row.v[0],
            row.v[1],
            row.v[2]
        );
    }
    write_atomic(&dir.join("trajectories.csv"), tr.as_bytes())?;
    let tracks = serde_json::to_string(&r.world.track_sequence()).expect("serialisable");
    write_atomic(&dir.join("tracks.json"), tracks.as_bytes())?;
    let events = serde_json::to_string_pretty(&r.world.events).expect("serialisable");
    write_atomic(&dir.join("events.json"), events.as_bytes())?;
    let cfg = toml::to_string(scenario.config()).expect("serialisable");
    write_atomic(
        &dir.join("config.toml"),
        format!("# resolved config of scenario {}\n{cfg}", scenario.name()).as_bytes(),
    )?;
    let summary = serde_json::to_string_pretty(&summary_json(scenario, r)).expect("serialisable");
    write_atomic(&dir.join("metrics.json"), format!("{summary}\n").as_bytes())
}
