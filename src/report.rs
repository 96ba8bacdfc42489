//! `report.html`: one self-contained page (inline style, every image embedded as a data URL, no external address)
//! built from `validate`'s report and the files its stages wrote.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use base64::Engine as _;
use serde_json::Value;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn cell(v: &Value) -> String {
    match v {
        Value::Null => "–".into(),
        Value::Number(n) => match n.as_f64() {
            Some(x) if n.is_f64() => format!("{x:.3}"),
            _ => n.to_string(),
        },
        Value::String(s) => esc(s),
        other => esc(&other.to_string()),
    }
}

/// An embedded PNG/JPEG figure, or nothing when the file is missing.
fn figure(path: &Path, caption: &str) -> String {
    let Ok(bytes) = std::fs::read(path) else {
        return String::new();
    };
    let mime = if path.extension().is_some_and(|e| e == "jpg" || e == "jpeg") {
        "image/jpeg"
    } else {
        "image/png"
    };
    let b64 = base64::engine::general_purpose::STANDARD.encode(bytes);
    format!(
        "<figure><img alt=\"{c}\" src=\"data:{mime};base64,{b64}\"><figcaption>{c}</figcaption></figure>\n",
        c = esc(caption)
    )
}

fn table(head: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = String::from("<table><tr>");
    for h in head {
        let _ = write!(s, "<th>{}</th>", esc(h));
    }
    s.push_str("</tr>\n");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            let _ = write!(s, "<td>{c}</td>");
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</table>\n");
    s
}

/// Every run side by side (`report["comparison"]`); a cell that differs from ground truth beyond the
/// tolerance is highlighted, with its 95 % interval over seeds when there are several.
fn comparison(c: &Value) -> String {
    let runs: Vec<String> = c["runs"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|r| r.as_str().map(String::from))
        .collect();
    let mut s = String::from("<table><tr><th>metric</th>");
    for r in &runs {
        let _ = write!(s, "<th>{}</th>", esc(&r.replace('_', " ")));
    }
    s.push_str("</tr>\n");
    for row in c["metrics"].as_array().into_iter().flatten() {
        let _ = write!(s, "<tr><td>{}</td>", cell(&row["metric"]));
        for r in &runs {
            let x = &row["runs"][r];
            let ci = match x["ci95"].as_array() {
                Some(v) if v.len() == 2 => {
                    format!("<br><small>[{}, {}]</small>", cell(&v[0]), cell(&v[1]))
                }
                _ => String::new(),
            };
            let unset = x["unset"].as_u64().unwrap_or(0);
            let unset = if unset > 0 && x["value"].is_null() {
                format!("<small> unset in {unset}</small>")
            } else {
                String::new()
            };
            let class = if x["differs"].as_bool() == Some(true) {
                " class=\"differs\""
            } else {
                ""
            };
            let _ = write!(s, "<td{class}>{}{ci}{unset}</td>", cell(&x["value"]));
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</table>\n");
    s
}

/// What a camera run's verdict means, and the negative control's outcome when it was flown.
fn negative_control_section(nc: &Value) -> String {
    let mut s = String::from(
        "<p>A camera run's decisions come from the swarm's own tracks: every perception mode feeds one tracker \
         (ground truth as a perfect detector), threats are declared on confirmed tracks, and friend-or-foe uses the \
         friends' broadcast positions with their uncertainty. So a camera run's verdict measures the swarm \
         algorithm flying its own perception; the tracking (HOTA, MOTA, IDF1, ID switches) and decision metrics \
         (false fissions, missed detections) in the comparison say how good that perception was.</p>\n",
    );
    if nc.is_object() {
        let failed = nc["failed_as_it_should"] == true;
        let _ = writeln!(
            s,
            "<p class=\"{}\">Negative control ({}: miss rate {}, {} false alarms per frame): its checks {} on {} of {} seeds{}</p>",
            if failed { "pass" } else { "fail" },
            cell(&nc["run"]),
            cell(&nc["setting"]["miss_rate"]),
            cell(&nc["setting"]["false_alarms_per_frame"]),
            if failed { "failed" } else { "passed" },
            cell(&nc["seeds_failing"]),
            cell(&nc["seeds"]),
            if failed {
                ", as they should: the verdict depends on perception."
            } else {
                ": a degraded detector went unnoticed, so the checks cannot tell good perception from bad."
            }
        );
    }
    s
}

/// The verdict: PASS/FAIL in large, then one row per run and check.
fn verdict_section(v: &Value) -> String {
    let passed = v["passed"].as_bool() == Some(true);
    let mut s = format!(
        "<h2 class=\"{}\">Verdict: {}</h2>\n<p>{} of {} checks failed (each check on each run, over its seeds).</p>\n",
        if passed { "pass" } else { "fail" },
        if passed { "PASS" } else { "FAIL" },
        cell(&v["failed"]),
        cell(&v["checks"]),
    );
    let rows: Vec<Vec<String>> = v["results"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|r| {
            let ok = r["passed"].as_bool() == Some(true);
            let values: Vec<String> = r["outcomes"]
                .as_array()
                .into_iter()
                .flatten()
                .take(6)
                .map(|o| cell(&o["value"]))
                .collect();
            vec![
                format!(
                    "<span class=\"{}\">{}</span>",
                    if ok { "pass" } else { "fail" },
                    if ok { "PASS" } else { "FAIL" }
                ),
                cell(&r["run"]),
                cell(&r["check"]),
                format!("{}/{}", cell(&r["passed_seeds"]), cell(&r["seeds"])),
                values.join(" "),
            ]
        })
        .collect();
    let t = table(&["", "run", "check", "seeds passed", "values"], &rows);
    s.push_str(&t.replacen("<table>", "<table class=\"verdict\">", 1));
    s
}

fn detection_rows(d: &Value) -> Vec<Vec<String>> {
    let mut rows = vec![vec![
        "all".into(),
        cell(&d["precision"]),
        cell(&d["recall"]),
        cell(&d["range_error_m"]),
        String::new(),
        String::new(),
    ]];
    for b in d["by_distance"].as_array().into_iter().flatten() {
        rows.push(vec![
            cell(&b["band"]),
            cell(&b["precision"]),
            cell(&b["recall"]),
            cell(&b["range_error_m"]),
            cell(&b["visible"]),
            cell(&b["sightings"]),
        ]);
    }
    rows
}

/// The page: the verdict first, then every run compared, detection, pictures (from the first seed of the ground
/// truth run `gt_run` and the first camera run `camera_run`), seconds per stage.
pub fn html(report: &Value, site: &Path, gt_run: &Path, camera_run: &Path) -> Result<String> {
    let mut s = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>swarmtwin validation report</title>\n\
         <style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}\
         table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}\
         th{background:#eee}td:first-child{text-align:left}img{max-width:100%;border:1px solid #ccc}\
         .pass{color:#1a7f37}.fail{color:#c0261d;font-weight:bold}td.differs{background:#ffe3b3;font-weight:bold}table.verdict td{text-align:left}\
         figure{margin:1em 0}figcaption{font-size:90%;color:#555}</style></head><body>\n",
    );
    let seeds = report["seeds"].as_array().map_or(1, Vec::len);
    let _ = writeln!(
        s,
        "<h1>Swarm validation in the reconstructed site</h1>\n<p>Photos <code>{}</code>, scenario <b>{}</b>, {}.</p>",
        cell(&report["images"]),
        cell(&report["scenario"]),
        if seeds > 1 {
            format!("{seeds} seeds from {}", cell(&report["seed"]))
        } else {
            format!("seed {}", cell(&report["seed"]))
        }
    );
    s.push_str(&verdict_section(&report["verdict"]));
    s.push_str(&negative_control_section(&report["negative_control"]));
    let c = &report["comparison"];
    let _ = writeln!(
        s,
        "<h2>Every run compared</h2>\n<p>The same scenario and seeds; ground-truth perception, camera perception in each condition, and the realistic channel. {} Highlighted: more than {} % away from ground truth (or set in one and unset in the other). SINR in dB: the mean of every parent link's dB value and the 5th percentile, comparable across channel models.</p>",
        if seeds > 1 {
            "Each cell is the mean over seeds with its 95 % interval."
        } else {
            ""
        },
        c["tolerance"]
            .as_f64()
            .map_or("-".into(), |t| format!("{:.0}", 100.0 * t))
    );
    s.push_str(&comparison(c));
    let d = &report["detection"];
    let _ = writeln!(
        s,
        "<h2>Detection from rendered camera frames ({})</h2>\n<p>Against the disturbances' true positions: recall over those a camera could see (in its image, within range, line of sight clear of the site), precision over its foe sightings, mean absolute range error of the matched ones.</p>",
        cell(&d["conditions"])
    );
    s.push_str(&table(
        &[
            "distance",
            "precision",
            "recall",
            "range error (m)",
            "visible",
            "sightings",
        ],
        &detection_rows(d),
    ));
    if let Some(rows) = d["by_detector"].as_array().filter(|r| r.len() > 1) {
        s.push_str(
            "<h3>By detector</h3>\n<p><code>change</code> differences each frame against the empty site rendered \
             from the same pose, a background the simulator knows exactly and a real UAV never has: an upper bound. \
             <code>egomotion</code> compares with the UAV's own previous frame warped by its known motion and depth \
             (no map); <code>onnx:</code> is a user's model. Recall and precision by distance band (0-10 / 10-20 / \
             20-40 / 40+ m).</p>\n",
        );
        let band = |r: &Value, k: &str| -> String {
            r["by_distance"]
                .as_array()
                .map(|bs| {
                    bs.iter()
                        .map(|b| cell(&b[k]))
                        .collect::<Vec<_>>()
                        .join(" / ")
                })
                .unwrap_or_default()
        };
        let rows: Vec<Vec<String>> = rows
            .iter()
            .map(|r| {
                vec![
                    esc(r["detector"].as_str().unwrap_or("")),
                    esc(r["conditions"].as_str().unwrap_or("")),
                    cell(&r["precision"]),
                    cell(&r["recall"]),
                    band(r, "precision"),
                    band(r, "recall"),
                    cell(&r["range_error_m"]),
                    cell(&r["frames_per_second"]),
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "detector",
                "condition",
                "precision",
                "recall",
                "precision by distance",
                "recall by distance",
                "range error (m)",
                "frames/s",
            ],
            &rows,
        ));
    }
    if let Some(m) = d["by_condition"].as_object() {
        s.push_str("<h3>By condition</h3>\n");
        let rows: Vec<Vec<String>> = m
            .iter()
            .map(|(c, v)| {
                vec![
                    esc(c),
                    cell(&v["precision"]),
                    cell(&v["recall"]),
                    cell(&v["range_error_m"]),
                    cell(&v["friend_rejections"]),
                    cell(&v["frames_per_second"]),
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "condition",
                "precision",
                "recall",
                "range error (m)",
                "friends rejected",
                "frames/s",
            ],
            &rows,
        ));
    }
    s.push_str("<h2>Pictures</h2>\n");
    s.push_str(&figure(
        &camera_run.join("camera_mosaic.png"),
        "All UAV cameras at the tick with the most foe sightings (red: foe, green: friend known over the links)",
    ));
    s.push_str(&figure(
        &gt_run.join("trajectories_top.png"),
        "Trajectories over the site, ground-truth perception",
    ));
    s.push_str(&figure(
        &camera_run.join("trajectories_top.png"),
        "Trajectories over the site, camera perception",
    ));
    s.push_str(&figure(
        &camera_run.join("timeseries.png"),
        "Swarm metrics over time, camera perception",
    ));
    s.push_str(&figure(
        &site.join("mesh/top_view.png"),
        "The site's collision mesh, top view",
    ));
    let _ = writeln!(s, "<h2>Time per stage</h2>");
    let rows: Vec<Vec<String>> = report["seconds"]
        .as_object()
        .into_iter()
        .flatten()
        .map(|(k, v)| vec![esc(k), cell(v)])
        .collect();
    s.push_str(&table(&["stage", "seconds"], &rows));
    if let Some(r) = report["reused"].as_array().filter(|r| !r.is_empty()) {
        let names: Vec<String> = r.iter().map(cell).collect();
        let _ = writeln!(
            s,
            "<p>Reused from an earlier call with the same configuration: {}.</p>",
            names.join(", ")
        );
    }
    s.push_str("</body></html>\n");
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn self_contained_and_images_decode() {
        let dir = tempfile::tempdir().expect("tmp");
        let runs = dir.path().join("runs");
        std::fs::create_dir_all(runs.join("camera_clear")).expect("mkdir");
        image::RgbImage::from_pixel(4, 3, image::Rgb([10, 200, 30]))
            .save(runs.join("camera_clear/camera_mosaic.png"))
            .expect("png");
        let report = serde_json::json!({
            "images": "photos", "scenario": "fission_fusion", "seed": 0,
            "detection": {"conditions": "clear", "precision": 0.9, "recall": 0.5, "range_error_m": 1.2,
                          "by_distance": [{"band": "0-10 m", "precision": 1.0, "recall": null, "visible": 0, "sightings": 2}],
                          "by_condition": {"clear": {"precision": 0.9}}},
            "verdict": {"passed": false, "failed": 1, "checks": 2, "results": [
                {"run": "ground_truth", "check": "collisions == 0", "passed": true, "passed_seeds": 1, "seeds": 1, "outcomes": [{"value": 0.0}]},
                {"run": "camera_fog", "check": "fusion_time_s <= 120", "passed": false, "passed_seeds": 0, "seeds": 1, "outcomes": [{"value": 137.0}]}]},
            "comparison": {"runs": ["ground_truth", "camera_fog"], "tolerance": 0.1, "metrics": [
                {"metric": "fission_time_s", "runs": {"ground_truth": {"value": 34.0, "differs": false}, "camera_fog": {"value": 36.0, "differs": false}}},
                {"metric": "fusion_time_s", "runs": {"ground_truth": {"value": 91.0, "differs": false}, "camera_fog": {"value": 137.0, "differs": true}}}]},
            "seconds": {"train": 12.5},
        });
        let page = html(
            &report,
            dir.path(),
            &runs.join("ground_truth"),
            &runs.join("camera_clear"),
        )
        .expect("html");
        assert!(
            !page.contains("http://") && !page.contains("https://"),
            "no external address"
        );
        let imgs: Vec<&str> = page.split("src=\"data:image/png;base64,").skip(1).collect();
        assert_eq!(imgs.len(), 1);
        for i in imgs {
            let b64 = &i[..i.find('"').expect("closing quote")];
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(b64)
                .expect("base64");
            let img = image::load_from_memory(&bytes).expect("decodes");
            assert_eq!((img.width(), img.height()), (4, 3));
        }
        assert!(page.contains("<td>34.000</td>") && page.contains("<td>36.000</td>"));
        // The verdict comes before everything else, and the fog run's late fusion is highlighted.
        let v = page.find("Verdict: FAIL").expect("verdict");
        assert!(v < page.find("Every run compared").expect("comparison"));
        assert!(v < page.find("Detection from").expect("detection"));
        assert!(
            page.contains("<td class=\"differs\">137.000</td>"),
            "{page}"
        );
    }
}
