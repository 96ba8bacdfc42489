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

fn comparison(a: &Value, b: &Value, names: [&str; 2]) -> String {
    let keys: Vec<String> = a
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    let rows: Vec<Vec<String>> = keys
        .iter()
        .map(|k| vec![esc(k), cell(&a[k]), cell(&b[k])])
        .collect();
    table(&["metric", names[0], names[1]], &rows)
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

pub fn html(report: &Value, site: &Path, runs: &Path, camera_run: &str) -> Result<String> {
    let mut s = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>swarmtwin validation report</title>\n\
         <style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}\
         table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}\
         th{background:#eee}td:first-child{text-align:left}img{max-width:100%;border:1px solid #ccc}\
         figure{margin:1em 0}figcaption{font-size:90%;color:#555}</style></head><body>\n",
    );
    let _ = writeln!(
        s,
        "<h1>Swarm validation in the reconstructed site</h1>\n<p>Photos <code>{}</code>, scenario <b>{}</b>, seed {}.</p>",
        cell(&report["images"]),
        cell(&report["scenario"]),
        cell(&report["seed"])
    );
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
    let p = &report["perception_comparison"];
    s.push_str("<h2>Ground truth vs camera perception</h2>\n<p>The same scenario and seed; the difference is what sensor-in-the-loop validation shows.</p>\n");
    s.push_str(&comparison(
        &p["ground_truth"],
        &p["camera"],
        ["ground truth", "camera"],
    ));
    let c = &report["channel_comparison"];
    s.push_str("<h2>Paper vs realistic channel</h2>\n<p>Ground-truth perception; the realistic channel decides every link (path loss, shadowing, fading, line of sight from the site mesh).</p>\n");
    s.push_str(&comparison(
        &c["paper"],
        &c["realistic"],
        ["paper", "realistic"],
    ));
    s.push_str("<h2>Pictures</h2>\n");
    s.push_str(&figure(
        &runs.join(camera_run).join("camera_mosaic.png"),
        "All UAV cameras at the tick with the most foe sightings (red: foe, green: friend known over the links)",
    ));
    s.push_str(&figure(
        &runs.join("ground_truth/trajectories_top.png"),
        "Trajectories over the site, ground-truth perception",
    ));
    s.push_str(&figure(
        &runs.join(camera_run).join("trajectories_top.png"),
        "Trajectories over the site, camera perception",
    ));
    s.push_str(&figure(
        &runs.join(camera_run).join("timeseries.png"),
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
            "perception_comparison": {"ground_truth": {"fission_time_s": 34.0}, "camera": {"fission_time_s": 36.0}},
            "channel_comparison": {"paper": {"collisions": 0}, "realistic": {"collisions": 1}},
            "seconds": {"train": 12.5},
        });
        let page = html(&report, dir.path(), &runs, "camera_clear").expect("html");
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
    }
}
