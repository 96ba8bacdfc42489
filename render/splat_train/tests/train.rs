//! Training end to end on lavapipe: it learns, resuming is exact, NaNs stop it with the last checkpoint kept, and
//! bad sites are clear errors.

use std::path::Path;

use splat_render::GpuContext;
use splat_train::checkpoint;
use splat_train::config::{OptimizerDevice, StrategyKind};
use splat_train::trainer::{Device, Raster, RunFiles, evaluate, train};
use splat_train::{LossDevice, TrainConfig, TrainError, synthetic};

fn gpu() -> GpuContext {
    GpuContext::new().expect("a wgpu adapter (install mesa-vulkan-drivers for lavapipe)")
}

fn small_config(steps: u32) -> TrainConfig {
    let mut cfg = TrainConfig {
        steps,
        max_resolution: 48,
        seed: 7,
        checkpoint_every: 20,
        sh_degree_interval: 40,
        ..Default::default()
    };
    cfg.densify.refine_start = 30;
    cfg.densify.refine_every = 30;
    cfg
}

/// Mean distance between the splat positions of two runs with the same splat count.
fn mean_distance(a: &splat_train::TrainResult, b: &splat_train::TrainResult) -> f32 {
    let (p, q) = (&a.model.splats.means, &b.model.splats.means);
    p.iter()
        .zip(q)
        .map(|(x, y)| (*x - *y).length())
        .sum::<f32>()
        / p.len() as f32
}

fn none() -> RunFiles {
    RunFiles {
        checkpoint: None,
        resume: None,
        stop_after: None,
        stop: None,
    }
}

#[test]
fn training_improves_held_out_psnr_and_densifies() {
    let ctx = gpu();
    let (data, init) = synthetic::dataset(Device::Gpu(&ctx), 16, 48, 8, 800, 2, 1).unwrap();
    assert_eq!((data.train.len(), data.eval.len()), (14, 2));
    let cfg = small_config(200);
    let mut r = Raster::new(Device::Gpu(&ctx));
    let before = evaluate(
        &mut r,
        &splat_train::model::Model::new(init.clone()),
        0,
        &data.eval,
        &data.eval_interior,
        &cfg,
    )
    .unwrap()
    .0
    .psnr;
    let mut reports = Vec::new();
    let out = train(Device::Gpu(&ctx), &cfg, &data, init, none(), &mut |s| {
        reports.push(*s)
    })
    .unwrap();
    let after = out.evaluations.last().unwrap().held_out.psnr;
    println!(
        "held-out PSNR {before:.2} -> {after:.2} dB, {} splats",
        out.model.len()
    );
    assert!(
        after > before + 4.0,
        "held-out PSNR {before:.2} -> {after:.2} dB"
    );
    assert!(after > 18.0);
    assert_eq!(reports.len(), 200);
    assert!(
        reports
            .iter()
            .any(|s| s.refine.duplicated + s.refine.split > 0),
        "no densification happened"
    );
    assert!(out.model.len() > 800);
}

#[test]
fn the_held_out_curve_is_recorded_and_the_best_model_kept() {
    let ctx = gpu();
    let (data, init) = synthetic::dataset(Device::Gpu(&ctx), 16, 48, 8, 800, 2, 1).unwrap();
    let mut cfg = small_config(120);
    cfg.eval_every = 30;
    let out = train(
        Device::Gpu(&ctx),
        &cfg,
        &data,
        init.clone(),
        none(),
        &mut |_| {},
    )
    .unwrap();
    let steps: Vec<u32> = out.evaluations.iter().map(|e| e.step).collect();
    assert_eq!(steps, vec![30, 60, 90, 120]);
    // The best evaluation before the last is held, with the model as it was then.
    let best = out
        .best
        .as_ref()
        .expect("a best model before the last step");
    let earlier = &out.evaluations[..3];
    let top = earlier
        .iter()
        .map(|e| e.held_out.psnr)
        .fold(f32::MIN, f32::max);
    assert_eq!(best.psnr, top);
    let at = earlier.iter().find(|e| e.step == best.step).unwrap();
    assert_eq!(best.splats.len(), at.splats);
    assert_eq!(best.renders.len(), data.eval.len());
    // The guard keeps it only when it beats the last by more than the margin.
    let last = out.evaluations.last().unwrap().held_out.psnr;
    let kept = splat_train::site::guard_keeps(best.step, &out.evaluations, 0.05);
    assert_eq!(kept.is_some(), best.psnr > last + 0.05);
    assert!(splat_train::site::guard_keeps(best.step, &out.evaluations, f32::INFINITY).is_none());
    // Off: nothing is held.
    cfg.keep_best = false;
    let off = train(Device::Gpu(&ctx), &cfg, &data, init, none(), &mut |_| {}).unwrap();
    assert!(off.best.is_none());
}

#[test]
fn training_with_the_gpu_loss_follows_training_with_the_cpu_loss() {
    // Same loss, computed on the GPU (the gradient image never leaves it) or on the CPU (uploaded): reruns of
    // each are bit-identical, and the two runs end at the same quality with the same splats.
    let ctx = gpu();
    let (data, init) = synthetic::dataset(Device::Gpu(&ctx), 10, 32, 8, 300, 1, 4).unwrap();
    let run = |device| {
        let mut cfg = small_config(60);
        cfg.loss_device = device;
        train(
            Device::Gpu(&ctx),
            &cfg,
            &data,
            init.clone(),
            none(),
            &mut |_| {},
        )
        .unwrap()
    };
    let (gpu_run, cpu_run) = (run(LossDevice::Gpu), run(LossDevice::Cpu));
    assert!(
        run(LossDevice::Gpu).model == gpu_run.model,
        "GPU-loss reruns differ"
    );
    let (a, b) = (
        gpu_run.evaluations.last().unwrap().held_out.psnr,
        cpu_run.evaluations.last().unwrap().held_out.psnr,
    );
    println!("held-out PSNR: GPU loss {a:.3} dB, CPU loss {b:.3} dB");
    assert!((a - b).abs() < 0.05, "GPU loss {a} dB vs CPU loss {b} dB");
    assert_eq!(gpu_run.model.len(), cpu_run.model.len());
    // Adam's sign-like steps amplify the last-bit differences of a few splats; on average they stay put.
    let mean = mean_distance(&gpu_run, &cpu_run);
    println!("splat positions: mean difference {mean:e}");
    assert!(
        mean < 5e-3,
        "splat positions differ by {mean} on average (scene about 2 units across)"
    );
}

#[test]
fn training_on_the_cpu_path_follows_the_wgpu_path() {
    // The native CPU renderer's forward and backward (loss and optimiser on the CPU) against the wgpu passes with
    // the CPU loss and optimiser: for both strategies the runs end at the same quality with the same splat count;
    // CPU-path reruns are bit-identical, with 1 thread or several.
    let ctx = gpu();
    let (data, init) = synthetic::dataset(Device::Cpu, 10, 32, 8, 300, 1, 4).unwrap();
    for strategy in [StrategyKind::Default, StrategyKind::Mcmc] {
        let mut cfg = small_config(80);
        cfg.strategy = strategy;
        cfg.loss_device = LossDevice::Cpu;
        cfg.optimizer_device = OptimizerDevice::Cpu;
        cfg.mcmc.refine_start = 20;
        cfg.mcmc.refine_every = 20;
        let run = |device| train(device, &cfg, &data, init.clone(), none(), &mut |_| {}).unwrap();
        let (wgpu_run, cpu_run) = (run(Device::Gpu(&ctx)), run(Device::Cpu));
        let one_thread = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| run(Device::Cpu));
        assert!(
            one_thread.model == cpu_run.model,
            "{strategy:?}: CPU-path reruns differ"
        );
        let (a, b) = (
            wgpu_run.evaluations.last().unwrap().held_out.psnr,
            cpu_run.evaluations.last().unwrap().held_out.psnr,
        );
        println!("{strategy:?}: held-out PSNR wgpu {a:.3} dB, cpu {b:.3} dB");
        assert!(
            (a - b).abs() < 0.1,
            "{strategy:?}: wgpu {a} dB vs cpu {b} dB"
        );
        assert_eq!(wgpu_run.model.len(), cpu_run.model.len(), "{strategy:?}");
        assert!(cpu_run.adapter.starts_with("cpu"), "{}", cpu_run.adapter);
    }
}

#[test]
fn the_gpu_resident_step_follows_the_cpu_step() {
    // The optimiser step on the GPU (parameters and moments stay there, the model read back to refine) or on the
    // CPU (the model uploaded every step): for both strategies, with refines, MCMC's regularisers and noise, and
    // an SH degree schedule, the runs end at the same quality with the same splat count; GPU reruns are
    // bit-identical.
    let ctx = gpu();
    let (data, init) = synthetic::dataset(Device::Gpu(&ctx), 10, 32, 8, 300, 1, 4).unwrap();
    for strategy in [StrategyKind::Default, StrategyKind::Mcmc] {
        let run = |device| {
            let mut cfg = small_config(80);
            cfg.strategy = strategy;
            cfg.loss_device = LossDevice::Cpu;
            cfg.optimizer_device = device;
            cfg.mcmc.refine_start = 20;
            cfg.mcmc.refine_every = 20;
            cfg.mcmc.opacity_reg = 0.01;
            cfg.mcmc.scale_reg = 0.01;
            train(
                Device::Gpu(&ctx),
                &cfg,
                &data,
                init.clone(),
                none(),
                &mut |_| {},
            )
            .unwrap()
        };
        let (gpu_run, cpu_run) = (run(OptimizerDevice::Gpu), run(OptimizerDevice::Cpu));
        assert!(
            run(OptimizerDevice::Gpu).model == gpu_run.model,
            "{strategy:?}: GPU-step reruns differ"
        );
        let (a, b) = (
            gpu_run.evaluations.last().unwrap().held_out.psnr,
            cpu_run.evaluations.last().unwrap().held_out.psnr,
        );
        println!("{strategy:?}: held-out PSNR: GPU step {a:.3} dB, CPU step {b:.3} dB");
        assert!(
            (a - b).abs() < 0.05,
            "{strategy:?}: GPU step {a} dB vs CPU step {b} dB"
        );
        assert_eq!(gpu_run.model.len(), cpu_run.model.len(), "{strategy:?}");
        assert!(gpu_run.model.len() > 300, "{strategy:?}: no growth");
        let mean = mean_distance(&gpu_run, &cpu_run);
        println!("{strategy:?}: splat positions: mean difference {mean:e}");
        assert!(mean < 5e-3, "{strategy:?}: positions differ by {mean}");
        // The optimiser state came back too (checkpoints of a GPU run hold it).
        assert!(gpu_run.model.adam[0].v.iter().any(|v| *v > 0.0));
    }
}

#[test]
fn a_killed_run_resumed_from_its_checkpoint_equals_the_uninterrupted_run() {
    // Both optimiser paths: the GPU-resident one reads its moments and statistics back for the checkpoint.
    for device in [OptimizerDevice::Cpu, OptimizerDevice::Gpu] {
        resume_equals_uninterrupted(device);
    }
}

#[test]
fn a_stop_request_ends_training_naming_the_checkpoint() {
    let ctx = gpu();
    let (data, init) = synthetic::dataset(Device::Gpu(&ctx), 10, 32, 8, 300, 1, 2).unwrap();
    let cfg = small_config(70);
    fn stop() -> bool {
        true
    }
    let files = RunFiles {
        checkpoint: None,
        resume: None,
        stop_after: None,
        stop: Some(stop),
    };
    let mut steps = 0;
    let e = train(Device::Gpu(&ctx), &cfg, &data, init, files, &mut |_| {
        steps += 1
    })
    .err()
    .expect("interrupted");
    assert_eq!(steps, 1, "it stops after the first step");
    assert!(
        matches!(e, splat_train::TrainError::Interrupted { step: 1, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("--resume"), "{e}");
}

fn resume_equals_uninterrupted(device: OptimizerDevice) {
    let ctx = gpu();
    let (data, init) = synthetic::dataset(Device::Gpu(&ctx), 10, 32, 8, 300, 1, 2).unwrap();
    let mut cfg = small_config(70);
    cfg.optimizer_device = device;
    // With per-view appearance learning on: its transforms and moments must come back from the checkpoint too.
    cfg.appearance = splat_train::appearance::AppearanceConfig {
        enabled: true,
        start: 10,
        ..Default::default()
    };
    let whole = train(
        Device::Gpu(&ctx),
        &cfg,
        &data,
        init.clone(),
        none(),
        &mut |_| {},
    )
    .unwrap();

    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("checkpoint.bin");
    // Killed after step 55: the last checkpoint is step 40 (every 20), so 15 steps are redone.
    let files = RunFiles {
        checkpoint: Some(ckpt.clone()),
        resume: None,
        stop_after: Some(55),
        stop: None,
    };
    train(
        Device::Gpu(&ctx),
        &cfg,
        &data,
        init.clone(),
        files,
        &mut |_| {},
    )
    .unwrap();
    let c = checkpoint::load(&ckpt).unwrap();
    assert_eq!(c.step, 40);
    let files = RunFiles {
        checkpoint: Some(ckpt.clone()),
        resume: Some(c),
        stop_after: None,
        stop: None,
    };
    let resumed = train(Device::Gpu(&ctx), &cfg, &data, init, files, &mut |_| {}).unwrap();
    assert_eq!(resumed.steps_run, 30);
    assert!(
        resumed.model == whole.model,
        "{device:?}: resumed and uninterrupted runs differ"
    );
    assert_eq!(
        resumed.evaluations.last().unwrap().held_out.psnr,
        whole.evaluations.last().unwrap().held_out.psnr
    );
}

#[test]
fn a_non_finite_value_stops_training_and_keeps_the_last_checkpoint() {
    for device in [OptimizerDevice::Cpu, OptimizerDevice::Gpu] {
        non_finite_stops(device);
    }
}

fn non_finite_stops(device: OptimizerDevice) {
    let ctx = gpu();
    let (data, init) = synthetic::dataset(Device::Gpu(&ctx), 10, 32, 8, 200, 0, 3).unwrap();
    let mut cfg = small_config(60);
    cfg.optimizer_device = device;
    cfg.checkpoint_every = 5;
    // Absurd scale steps overflow exp() within a few steps of the first refine.
    cfg.lr_scale = 1e6;
    cfg.lr_opacity = 1e6;
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("checkpoint.bin");
    let files = RunFiles {
        checkpoint: Some(ckpt.clone()),
        resume: None,
        stop_after: None,
        stop: None,
    };
    let err = match train(Device::Gpu(&ctx), &cfg, &data, init, files, &mut |_| {}) {
        Err(e) => e,
        Ok(_) => panic!("training with absurd learning rates finished"),
    };
    let msg = err.to_string();
    println!("{device:?}: {msg}");
    let TrainError::NotFinite { step, .. } = err else {
        panic!("expected a NotFinite error, got {msg}");
    };
    assert!(msg.contains(&format!("step {step}")));
    if step > 5 {
        let c = checkpoint::load(&ckpt).unwrap();
        assert!(c.step < step && c.model.first_non_finite().is_none());
        assert!(msg.contains("checkpoint.bin"));
    }
}

fn shared(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/datasets")
        .join(rel)
}

#[test]
fn bad_sites_are_clear_errors() {
    let ctx = gpu();
    let cfg = small_config(5);
    let run = splat_train::site::SiteRun::default();
    let d = tempfile::tempdir().unwrap();
    let empty = d.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = splat_train::site::train_site(Device::Gpu(&ctx), &empty, &cfg, &run, &mut |_| {})
        .unwrap_err();
    assert!(matches!(e, TrainError::NoModel { .. }), "{e}");
    assert!(e.to_string().contains("swarmtwin reconstruct"), "{e}");

    // The banana model with its photos missing, then one photo of the wrong shape, then no points.
    let site = d.path().join("site");
    let model = sparse_model::SparseModel::read(&shared("banana_brush/sparse/0")).unwrap();
    model
        .write(&site.join("sparse/0"), sparse_model::ModelFormat::Binary)
        .unwrap();
    std::fs::create_dir_all(site.join("images")).unwrap();
    let e = splat_train::site::train_site(Device::Gpu(&ctx), &site, &cfg, &run, &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(e, TrainError::Image { .. }) && e.to_string().contains(".JPG"),
        "{e}"
    );
    for im in model.images.values() {
        image::RgbImage::new(30, 30)
            .save(site.join("images").join(&im.name))
            .unwrap();
    }
    let e = splat_train::site::train_site(Device::Gpu(&ctx), &site, &cfg, &run, &mut |_| {})
        .unwrap_err();
    assert!(e.to_string().contains("different shape"), "{e}");
    let mut no_points = model.clone();
    no_points.points3d.clear();
    no_points
        .write(&site.join("sparse/0"), sparse_model::ModelFormat::Binary)
        .unwrap();
    let e = splat_train::site::train_site(Device::Gpu(&ctx), &site, &cfg, &run, &mut |_| {})
        .unwrap_err();
    assert!(matches!(e, TrainError::NoPoints { .. }), "{e}");
    let mut bad = cfg.clone();
    bad.max_resolution = 2;
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("max_resolution")
    );
}
