//! `simGetImages` / `simGetImage`: the vehicle's configured cameras rendered through an [`ImageSource`], encoded as
//! AirSim does (§4): PNG when `compress`, raw B, G, R bytes otherwise, one f32 channel when `pixels_as_float`.

use std::sync::Arc;

use glam::{DQuat, DVec3};
use rmpv::Value;

use crate::images::{CameraShot, Shot};
use crate::ned;
use crate::settings::CAMERA_NAMES;
use crate::shared::{Dialect, Shared, vehicle};
use crate::types::{self as t, ArgResult, ImageRequest};
use crate::world::World;

/// Camera name as the client gives it: `"0".."4"` alias the five standard cameras, `""` is the default one.
fn camera_name(name: &str) -> String {
    match name {
        "" => "front_center".into(),
        n => n
            .parse::<usize>()
            .ok()
            .and_then(|k| CAMERA_NAMES.get(k))
            .map_or_else(|| n.to_string(), |s| s.to_string()),
    }
}

/// The shot of vehicle `i`'s camera, and its pose in the vehicle's local NED frame.
fn shot(w: &World, i: usize, name: &str) -> ArgResult<(CameraShot, DVec3, DQuat)> {
    let v = &w.vehicles[i];
    let cam = v.cameras.get(&camera_name(name)).ok_or_else(|| {
        format!(
            "camera {name:?} of {} is not configured (cameras: {})",
            v.name,
            v.cameras.keys().cloned().collect::<Vec<_>>().join(", ")
        )
    })?;
    let body = ned::level_attitude_enu(v.state.psi);
    // Mount: FRD offsets and AirSim angles (pitch up, yaw clockwise) in the FLU body.
    let mount = DQuat::from_rotation_z(-cam.yaw_deg.to_radians())
        * DQuat::from_rotation_y(-cam.pitch_deg.to_radians())
        * DQuat::from_rotation_x(cam.roll_deg.to_radians());
    let attitude = body * mount;
    let offset = DVec3::new(cam.position[0], -cam.position[1], -cam.position[2]);
    let position = v.position() + body * offset;
    let r = w.cfg.radius;
    let mut bodies: Vec<(DVec3, f64, u8)> = w
        .vehicles
        .iter()
        .enumerate()
        .filter(|(j, _)| *j != i)
        .map(|(j, o)| (o.position(), r, (j + 1).min(200) as u8))
        .collect();
    bodies.extend(
        w.disturbances
            .iter()
            .enumerate()
            .filter(|(_, d)| d.active)
            .map(|(k, d)| (d.position, r, (201 + k).min(255) as u8)),
    );
    let f = w.frame();
    let local = f.global_ned(position) - v.spawn_ned;
    Ok((
        CameraShot {
            position,
            attitude,
            width: cam.width,
            height: cam.height,
            fov_deg: cam.fov_deg,
            bodies,
        },
        local,
        ned::attitude_enu_to_ned(attitude),
    ))
}

fn png(width: u32, height: u32, rgb: &[u8]) -> ArgResult<Vec<u8>> {
    let mut out = Vec::new();
    let enc = image::codecs::png::PngEncoder::new(&mut out);
    image::ImageEncoder::write_image(enc, rgb, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|e| format!("PNG encoding failed: {e}"))?;
    Ok(out)
}

fn segmentation_colour(id: u8) -> [u8; 3] {
    if id == 0 {
        return [128, 128, 128];
    }
    let h = (id as u32).wrapping_mul(2_654_435_761);
    [
        (h >> 24) as u8 | 0x40,
        (h >> 16) as u8 | 0x40,
        (h >> 8) as u8 | 0x40,
    ]
}

/// Encode one response from a rendered shot.
fn encode(
    req: &ImageRequest,
    s: &Shot,
    cam: &CameraShot,
    pose: (DVec3, DQuat),
    ts: u64,
) -> ArgResult<t::ImageResponse> {
    let (w, h) = (cam.width, cam.height);
    let fx = w as f64 / (2.0 * (cam.fov_deg.to_radians() / 2.0).tan());
    let perspective = || -> Vec<f32> {
        s.depth_planar
            .iter()
            .enumerate()
            .map(|(k, &z)| {
                let (i, j) = ((k as u32 % w) as f64 + 0.5, (k as u32 / w) as f64 + 0.5);
                let (x, y) = ((i - w as f64 / 2.0) / fx, (j - h as f64 / 2.0) / fx);
                (z as f64 * (x * x + y * y + 1.0).sqrt()) as f32
            })
            .collect()
    };
    // AirSim reports "nothing hit" depths as very far.
    let far = |d: Vec<f32>| -> Vec<f32> {
        d.into_iter()
            .map(|z| if z > 0.0 { z } else { 1e4 })
            .collect()
    };
    let rgb: Vec<u8>;
    let floats: Vec<f32>;
    match req.image_type {
        0 | 5 => {
            let px: Vec<[u8; 3]> = if req.image_type == 0 {
                s.rgb.clone()
            } else {
                s.segmentation
                    .iter()
                    .map(|&id| segmentation_colour(id))
                    .collect()
            };
            rgb = px.iter().flatten().copied().collect();
            floats = vec![];
        }
        1..=3 => {
            let d = if req.image_type == 2 {
                perspective()
            } else {
                s.depth_planar.clone()
            };
            let d = far(d);
            rgb = d
                .iter()
                .flat_map(|&z| {
                    let g = (255.0 * (z / 100.0).clamp(0.0, 1.0)) as u8;
                    [g, g, g]
                })
                .collect();
            floats = d;
        }
        other => {
            return Err(format!(
                "image_type {other} is not rendered; use Scene (0), DepthPlanar (1), DepthPerspective (2), DepthVis (3) or Segmentation (5)"
            ));
        }
    }
    let (bytes, floats) = if req.pixels_as_float {
        if floats.is_empty() {
            (vec![], rgb.chunks(3).map(|c| c[0] as f32 / 255.0).collect())
        } else {
            (vec![], floats)
        }
    } else if req.compress {
        (png(w, h, &rgb)?, vec![])
    } else {
        // Raw B, G, R.
        (
            rgb.chunks(3).flat_map(|c| [c[2], c[1], c[0]]).collect(),
            vec![],
        )
    };
    Ok(t::ImageResponse {
        image_data_uint8: bytes,
        image_data_float: floats,
        camera_position: pose.0,
        camera_name: req.camera_name.clone(),
        camera_orientation: pose.1,
        time_stamp: ts,
        message: String::new(),
        pixels_as_float: req.pixels_as_float,
        compress: req.compress,
        width: w,
        height: h,
        image_type: req.image_type,
    })
}

async fn render(
    shared: &Arc<Shared>,
    vehicle_arg: &Value,
    reqs: Vec<ImageRequest>,
) -> ArgResult<Vec<t::ImageResponse>> {
    let source = shared
        .images
        .clone()
        .ok_or_else(|| "this server renders no images (started without a renderer)".to_string())?;
    let (shots, ts) = {
        let w = shared.world();
        let i = vehicle(&w, vehicle_arg)?;
        let shots = reqs
            .iter()
            .map(|r| shot(&w, i, &r.camera_name))
            .collect::<ArgResult<Vec<_>>>()?;
        (shots, w.time_ns())
    };
    tokio::task::spawn_blocking(move || {
        reqs.iter()
            .zip(&shots)
            .map(|(req, (cam, p, q))| {
                let s = source.render(cam)?;
                encode(req, &s, cam, (*p, *q), ts)
            })
            .collect::<ArgResult<Vec<_>>>()
    })
    .await
    .map_err(|e| format!("rendering failed: {e}"))?
}

pub async fn get_images(shared: &Arc<Shared>, p: &[Value]) -> ArgResult<Value> {
    let reqs = t::arg_array(&p[0], "requests", t::arg_image_request)?;
    let out = render(shared, &p[1], reqs).await?;
    let cosys = shared.dialect == Dialect::Cosys;
    Ok(Value::Array(
        out.iter().map(|r| t::image_response(r, cosys)).collect(),
    ))
}

pub async fn get_image(shared: &Arc<Shared>, p: &[Value]) -> ArgResult<Value> {
    let req = ImageRequest {
        camera_name: t::string(&p[0], "camera_name")?,
        image_type: t::integer(&p[1], "image_type")?,
        pixels_as_float: false,
        compress: true,
    };
    let out = render(shared, &p[2], vec![req]).await?;
    Ok(Value::Binary(
        out.into_iter()
            .next()
            .map(|r| r.image_data_uint8)
            .unwrap_or_default(),
    ))
}
