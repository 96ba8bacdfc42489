//! A headless wgpu device: chosen from the environment, works on real GPUs and on Mesa lavapipe (CPU).
//!
//! Adapter choice: `WGPU_ADAPTER_NAME` (a case-insensitive substring of the adapter name) when set, else the
//! default adapter for `WGPU_POWER_PREF` (high performance unless set), over the backends in `WGPU_BACKEND`
//! (e.g. `vulkan`, `gl`; all native backends when unset).

use crate::error::RenderError;

/// One device and queue, plus what was chosen and its limits.
#[derive(Debug, Clone)]
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter_info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
}

/// The formats the passes render into, with the usage each needs (a GL adapter without float render targets, e.g.
/// llvmpipe through EGL when no Vulkan driver is installed, has no `Rgba32Float` attachment).
const NEEDED_FORMATS: [(wgpu::TextureFormat, wgpu::TextureUsages, &str); 2] = [
    (
        crate::gpu_types::MESH_LAYER_FORMAT,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
        "render into Rgba32Float textures (the mesh pass's layers)",
    ),
    (
        crate::gpu_types::MESH_DEPTH_FORMAT,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
        "render into Depth32Float textures (the mesh pass's depth)",
    ),
];

/// Refuse an adapter that lacks a format the passes need, naming it, before a pipeline fails on it.
fn check_capabilities(
    adapter: &wgpu::Adapter,
    info: &wgpu::AdapterInfo,
) -> Result<(), RenderError> {
    for (format, usage, what) in NEEDED_FORMATS {
        if !adapter
            .get_texture_format_features(format)
            .allowed_usages
            .contains(usage)
        {
            return Err(RenderError::Unsupported {
                adapter: format!("{} ({:?})", info.name, info.backend),
                what: what.to_string(),
            });
        }
    }
    Ok(())
}

impl GpuContext {
    /// Open the adapter the environment asks for (see the module docs).
    pub fn new() -> Result<Self, RenderError> {
        pollster::block_on(Self::new_async())
    }

    async fn new_async() -> Result<Self, RenderError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        if std::env::var_os("WGPU_BACKEND").is_none() {
            desc.backends = wgpu::Backends::PRIMARY | wgpu::Backends::GL;
        }
        let instance = wgpu::Instance::new(desc);
        let adapter = wgpu::util::initialize_adapter_from_env_or_default(&instance, None)
            .await
            .map_err(|e| RenderError::NoAdapter {
                detail: e.to_string(),
            })?;
        let adapter_info = adapter.get_info();
        check_capabilities(&adapter, &adapter_info)?;
        let supported = adapter.limits();
        // Ask for everything the adapter offers for storage sizes (lavapipe: 128 MiB per binding), the rest default.
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: supported.max_storage_buffer_binding_size,
            max_buffer_size: supported.max_buffer_size,
            max_storage_buffers_per_shader_stage: supported
                .max_storage_buffers_per_shader_stage
                .min(16),
            max_compute_workgroups_per_dimension: supported.max_compute_workgroups_per_dimension,
            max_texture_dimension_2d: supported.max_texture_dimension_2d,
            ..wgpu::Limits::default().using_resolution(supported.clone())
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("swarmtwin"),
                required_features: wgpu::Features::empty(),
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| RenderError::Device {
                adapter: adapter_info.name.clone(),
                detail: e.to_string(),
            })?;
        tracing::info!(
            adapter = %adapter_info.name,
            backend = ?adapter_info.backend,
            device_type = ?adapter_info.device_type,
            "GPU adapter"
        );
        Ok(Self {
            device,
            queue,
            adapter_info,
            limits,
        })
    }

    /// "name (backend, device type)", as written into reports.
    pub fn adapter_description(&self) -> String {
        format!(
            "{} ({:?}, {:?})",
            self.adapter_info.name, self.adapter_info.backend, self.adapter_info.device_type
        )
    }

    /// Whether the adapter is a CPU rasteriser (lavapipe / llvmpipe): training budgets need to be small.
    pub fn is_cpu(&self) -> bool {
        self.adapter_info.device_type == wgpu::DeviceType::Cpu
    }

    /// Largest storage binding in bytes (128 MiB on lavapipe).
    pub fn max_binding(&self) -> u64 {
        self.limits.max_storage_buffer_binding_size
    }

    /// Block until all submitted work is done.
    pub fn wait(&self) -> Result<(), RenderError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| RenderError::Gpu(e.to_string()))
    }
}
