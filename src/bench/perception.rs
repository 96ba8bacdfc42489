//! Camera perception in the loop (`bench perception`).

use anyhow::{Context, Result, bail};

use super::args::Args;

/// Camera perception in the loop: 20 UAVs, one camera each, a tick every 0.5 s of simulated time (the swarm step
/// set to 0.5 s so that 2 Hz is reached), on the site's trained splats; a row per renderer, camera size and
/// detector.
pub(super) fn bench_perception(a: &Args) -> Result<()> {
    let models = tempfile::tempdir()?;
    for size in &a.camera_sizes {
        let (w, h) = crate::simulate::parse_camera_size(size)?;
        for d in &a.detectors {
            let detector = if d == "onnx" {
                let stride = [4u32, 2, 1]
                    .into_iter()
                    .find(|s| w.is_multiple_of(*s) && h.is_multiple_of(*s))
                    .unwrap_or(1);
                let p = models.path().join(format!("colour_{w}x{h}.onnx"));
                std::fs::write(
                    &p,
                    perception::detector::onnx_model::colour_model(
                        w,
                        h,
                        stride,
                        swarm::perception::Bodies::default().colour,
                        0.1,
                        8.0,
                    ),
                )?;
                format!("onnx:{}", p.display())
            } else {
                d.clone()
            };
            for &renderer in &a.renderers {
                bench_perception_on(a, renderer, (w, h), &detector, d)?;
            }
        }
    }
    Ok(())
}

pub(super) fn bench_perception_on(
    a: &Args,
    renderer: splat_render::RendererKind,
    (w, h): (u32, u32),
    detector: &str,
    detector_label: &str,
) -> Result<()> {
    let site = a.site.clone();
    let mut scenario = swarm::load("fission_fusion", Some(0))?;
    let mut cfg = scenario.config().clone();
    cfg.perception.mode = swarm::threats::ThreatSource::Camera;
    cfg.perception.rate_hz = 2.0;
    cfg.time.dt_swarm = 0.5;
    cfg.time.duration = a.perception_seconds;
    cfg.perception.camera.width = w;
    cfg.perception.camera.height = h;
    cfg.perception.detection.detector = detector.to_string();
    cfg.validate()?;
    scenario = scenario.with_config(cfg.clone());
    let obstacles = crate::simulate::site_for_sim(Some(&site))?.obstacles;
    let sensor =
        crate::simulate::camera_sensor(&cfg, Some(&site), obstacles.clone(), None, renderer, None)
            .with_context(|| format!("bench perception renders the site {}", site.display()))?;
    let adapter = sensor.renderer_description().to_string();
    let t = std::time::Instant::now();
    let mut r = swarm::run_scenario_with_sensor(
        scenario.as_ref(),
        obstacles,
        None,
        Some(Box::new(sensor)),
        |_, _, _| {},
    );
    let wall = t.elapsed().as_secs_f64();
    let tmp = tempfile::tempdir()?;
    let cam = r.world.camera.as_mut().context("camera perception")?;
    if let Some(e) = &cam.error {
        bail!("camera perception failed {e}");
    }
    let stats = cam
        .sensor
        .finish(tmp.path())
        .map_err(|e| anyhow::anyhow!(e))?;
    let ticks = stats["ticks"].as_f64().unwrap_or(0.0);
    let sensor_seconds = stats["seconds"].as_f64().unwrap_or(wall);
    let row = serde_json::json!({
        "uavs": cfg.world.n_uavs,
        "width": cfg.perception.camera.width,
        "height": cfg.perception.camera.height,
        "rate_hz": cfg.perception.rate_hz,
        "splats": stats["splats"],
        // Camera frames (each rendered with its prior map) turned into detections per wall second of the sensor.
        "frames_per_second": ticks * cfg.world.n_uavs as f64 / sensor_seconds.max(1e-9),
        "sim_seconds_per_wall_second": cfg.time.duration / wall,
        "sensor_share": sensor_seconds / wall,
        "renderer": stats["renderer"],
        "adapter": adapter,
        "detector": detector_label,
    });
    if a.json {
        println!("{row}");
    } else {
        println!(
            "perception: {} UAVs x {}x{} at {} Hz, {}: {:.1} camera frames/s, {:.3} simulated s per wall s ({}: {})",
            row["uavs"],
            row["width"],
            row["height"],
            row["rate_hz"],
            detector_label,
            row["frames_per_second"].as_f64().unwrap_or(0.0),
            row["sim_seconds_per_wall_second"].as_f64().unwrap_or(0.0),
            row["renderer"],
            row["adapter"]
        );
    }
    Ok(())
}
