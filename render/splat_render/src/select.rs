//! Which rasteriser draws a scene: `renderer = auto | gpu | cpu` on every command that renders (and in the Python
//! package). Both paths give the same frames to f32 rounding (tests pin it): the wgpu passes ([`SplatRenderer`])
//! on a real GPU, the native CPU renderer ([`CpuRenderer`]) elsewhere. `auto` takes the GPU path on a GPU adapter
//! and the CPU path when the only adapter is a CPU emulation (Mesa's lavapipe / llvmpipe, several times slower than
//! the native renderer on the same cores) or when there is no adapter at all, and says which it took and why.

use std::borrow::Cow;
use std::fmt;
use std::str::FromStr;

use gaussians::Gaussians;

use crate::camera::Camera;
use crate::context::GpuContext;
use crate::cpu::CpuRenderer;
use crate::error::RenderError;
use crate::forward::{GpuScene, SplatRenderer};
use crate::mesh::{MeshScene, TriangleMesh};
use crate::types::{Frame, RenderSettings};

/// The renderer a user asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RendererKind {
    /// The GPU path on a real GPU, the CPU path on a CPU adapter or without one.
    #[default]
    Auto,
    /// The wgpu passes on whatever adapter the environment picks (lavapipe included).
    Gpu,
    /// The native CPU renderer (no wgpu device is opened).
    Cpu,
}

impl RendererKind {
    pub const NAMES: [&'static str; 3] = ["auto", "gpu", "cpu"];
}

impl fmt::Display for RendererKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Auto => "auto",
            Self::Gpu => "gpu",
            Self::Cpu => "cpu",
        })
    }
}

impl FromStr for RendererKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(Self::Auto),
            "gpu" => Ok(Self::Gpu),
            "cpu" => Ok(Self::Cpu),
            other => Err(format!(
                "unknown renderer {other:?}; choose one of {}",
                Self::NAMES.join(", ")
            )),
        }
    }
}

/// The path a renderer took.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RenderPath {
    Gpu,
    Cpu,
}

impl fmt::Display for RenderPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Gpu => "gpu",
            Self::Cpu => "cpu",
        })
    }
}

/// What `kind` resolves to on this machine: the wgpu context on the GPU path (None: the CPU path), and why (for
/// logs and reports).
pub fn resolve(kind: RendererKind) -> Result<(Option<GpuContext>, String), RenderError> {
    let threads = rayon::current_num_threads();
    let cpu = |why: String| (None, why);
    Ok(match kind {
        RendererKind::Cpu => cpu(format!("cpu (native, {threads} threads; asked for)")),
        RendererKind::Gpu => {
            let ctx = GpuContext::new()?;
            let why = format!("gpu on {} (asked for)", ctx.adapter_description());
            (Some(ctx), why)
        }
        RendererKind::Auto => match GpuContext::new() {
            Ok(ctx) if !ctx.is_cpu() => {
                let why = format!("gpu on {} (auto: a GPU adapter)", ctx.adapter_description());
                (Some(ctx), why)
            }
            Ok(ctx) => cpu(format!(
                "cpu (native, {threads} threads; auto: the only wgpu adapter, {}, emulates a GPU on the CPU)",
                ctx.adapter_description()
            )),
            Err(e) => cpu(format!(
                "cpu (native, {threads} threads; auto: no usable wgpu adapter: {e})"
            )),
        },
    })
}

enum Backend {
    Gpu {
        renderer: Box<SplatRenderer>,
        scene: GpuScene,
        /// The fixed meshes, uploaded once.
        fixed: Option<MeshScene>,
    },
    Cpu {
        renderer: CpuRenderer,
        splats: Gaussians,
    },
}

/// `fixed` followed by `meshes`, borrowed when there are no fixed meshes (camera perception's case, every tick).
fn with_fixed<'a>(fixed: &[TriangleMesh], meshes: &'a [TriangleMesh]) -> Cow<'a, [TriangleMesh]> {
    if fixed.is_empty() {
        Cow::Borrowed(meshes)
    } else {
        Cow::Owned(fixed.iter().chain(meshes).cloned().collect())
    }
}

/// A splat scene (and meshes drawn in every frame) ready to render on the path [`RendererKind`] resolved to.
pub struct SceneRenderer {
    backend: Backend,
    fixed: Vec<TriangleMesh>,
    description: String,
}

impl SceneRenderer {
    /// Resolve `kind` and load `splats` (and the `fixed` meshes, drawn in every frame) for it.
    pub fn new(
        kind: RendererKind,
        splats: &Gaussians,
        fixed: Vec<TriangleMesh>,
    ) -> Result<Self, RenderError> {
        let (ctx, description) = resolve(kind)?;
        tracing::info!("renderer: {description}");
        let backend = match ctx {
            Some(ctx) => {
                let renderer = Box::new(SplatRenderer::new(&ctx));
                let scene = renderer.upload(splats)?;
                let fixed = (!fixed.is_empty()).then(|| MeshScene::new(&ctx, &fixed));
                Backend::Gpu {
                    renderer,
                    scene,
                    fixed,
                }
            }
            None => {
                if splats.is_empty() {
                    return Err(RenderError::EmptyScene);
                }
                Backend::Cpu {
                    renderer: CpuRenderer::new(),
                    splats: splats.clone(),
                }
            }
        };
        Ok(Self {
            backend,
            fixed,
            description,
        })
    }

    pub fn path(&self) -> RenderPath {
        match self.backend {
            Backend::Gpu { .. } => RenderPath::Gpu,
            Backend::Cpu { .. } => RenderPath::Cpu,
        }
    }

    /// Which path renders and why, e.g. "cpu (native, 2 threads; auto: the only wgpu adapter, llvmpipe ..., emulates
    /// a GPU on the CPU)".
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Render every camera over the fixed meshes and `meshes`; frames in camera order.
    pub fn render(
        &mut self,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: &[TriangleMesh],
    ) -> Result<Vec<Frame>, RenderError> {
        match &mut self.backend {
            Backend::Gpu {
                renderer,
                scene,
                fixed,
            } => {
                if meshes.is_empty() {
                    return renderer.render(scene, cameras, settings, fixed.as_ref());
                }
                let all = with_fixed(&self.fixed, meshes);
                let uploaded = MeshScene::new(renderer.context(), &all);
                renderer.render(scene, cameras, settings, Some(&uploaded))
            }
            Backend::Cpu { renderer, splats } => {
                renderer.render(splats, cameras, settings, &with_fixed(&self.fixed, meshes))
            }
        }
    }

    /// Render every camera with the fixed meshes and `meshes`, and from the same projection and sorts without any
    /// mesh (the splats alone: a UAV's prior map of the static site). `(with, without)` per camera.
    pub fn render_with_prior(
        &mut self,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: &[TriangleMesh],
    ) -> Result<Vec<(Frame, Frame)>, RenderError> {
        let all = with_fixed(&self.fixed, meshes);
        match &mut self.backend {
            Backend::Gpu {
                renderer, scene, ..
            } => {
                let uploaded = MeshScene::new(renderer.context(), &all);
                renderer.render_with_prior(scene, cameras, settings, &uploaded)
            }
            Backend::Cpu { renderer, splats } => {
                renderer.render_with_prior(splats, cameras, settings, &all)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_parse_and_print() {
        for name in RendererKind::NAMES {
            assert_eq!(name.parse::<RendererKind>().unwrap().to_string(), name);
        }
        assert_eq!("CPU".parse::<RendererKind>(), Ok(RendererKind::Cpu));
        let err = "vulkan".parse::<RendererKind>().unwrap_err();
        assert!(err.contains("auto, gpu, cpu"), "{err}");
    }
}
