//! Small wgpu helpers shared by the passes: bind group layouts from a list of binding kinds, buffers, 1-D
//! dispatches that fit the 65 535-workgroup limit, and read-back.

use crate::error::RenderError;

/// What one binding of a compute or render stage holds.
#[derive(Debug, Clone, Copy)]
pub enum Binding {
    /// A uniform struct at a dynamic offset (one per camera).
    DynamicUniform,
    Uniform,
    StorageRead,
    StorageReadWrite,
    /// An array of unfilterable float textures read with `textureLoad` (one layer per camera of a batch).
    TextureArray,
}

pub fn layout(
    device: &wgpu::Device,
    label: &str,
    visibility: wgpu::ShaderStages,
    bindings: &[Binding],
) -> wgpu::BindGroupLayout {
    let entries: Vec<wgpu::BindGroupLayoutEntry> = bindings
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupLayoutEntry {
            binding: i as u32,
            visibility,
            ty: match b {
                Binding::DynamicUniform | Binding::Uniform => wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: matches!(b, Binding::DynamicUniform),
                    min_binding_size: None,
                },
                Binding::StorageRead | Binding::StorageReadWrite => wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage {
                        read_only: matches!(b, Binding::StorageRead),
                    },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                Binding::TextureArray => wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2Array,
                    multisampled: false,
                },
            },
            count: None,
        })
        .collect();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &entries,
    })
}

/// The shared declarations every splat pass starts with.
pub const COMMON_WGSL: &str = include_str!("forward/shaders/common.wgsl");

/// `(name, constants + common.wgsl + body)` for each shader of a pass family.
pub fn with_common(bodies: &[(&'static str, &str)]) -> Vec<(&'static str, String)> {
    bodies
        .iter()
        .map(|(name, body)| {
            (
                *name,
                format!("{}\n{COMMON_WGSL}\n{body}", crate::types::wgsl_constants()),
            )
        })
        .collect()
}

/// A compute pipeline for shader `name` of `sources` (from [`with_common`]).
pub fn named_pipeline(
    device: &wgpu::Device,
    sources: &[(&'static str, String)],
    name: &str,
    layouts: &[&wgpu::BindGroupLayout],
) -> wgpu::ComputePipeline {
    let source = sources
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| s.as_str())
        .unwrap_or_else(|| panic!("no shader named {name}"));
    compute_pipeline(device, name, source, layouts)
}

/// A compute pipeline for `source` (WGSL, entry point `main`) over the given bind group layouts.
pub fn compute_pipeline(
    device: &wgpu::Device,
    label: &str,
    source: &str,
    layouts: &[&wgpu::BindGroupLayout],
) -> wgpu::ComputePipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let layouts: Vec<Option<&wgpu::BindGroupLayout>> = layouts.iter().map(|l| Some(*l)).collect();
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &layouts,
        immediate_size: 0,
    });
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(label),
        layout: Some(&pipeline_layout),
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    })
}

/// A bind group whose entries are whole buffers (or a texture view), in binding order.
pub enum Resource<'a> {
    Buffer(&'a wgpu::Buffer),
    /// The first `size` bytes of a buffer (uniforms read at a dynamic offset).
    BufferHead(&'a wgpu::Buffer, u64),
    Texture(&'a wgpu::TextureView),
}

pub fn bind_group(
    device: &wgpu::Device,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    resources: &[Resource],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = resources
        .iter()
        .enumerate()
        .map(|(i, r)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: match r {
                Resource::Buffer(b) => b.as_entire_binding(),
                Resource::BufferHead(b, size) => {
                    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: b,
                        offset: 0,
                        size: wgpu::BufferSize::new(*size),
                    })
                }
                Resource::Texture(v) => wgpu::BindingResource::TextureView(v),
            },
        })
        .collect();
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// A zeroed storage buffer of at least 16 bytes that can be copied from and to.
pub fn storage(
    device: &wgpu::Device,
    label: &str,
    bytes: u64,
    extra: wgpu::BufferUsages,
) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16).next_multiple_of(16),
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST
            | extra,
        mapped_at_creation: false,
    })
}

/// Workgroups (x, y) covering `n` invocations of a 256-wide 1-D kernel (see `linear_index` in `common.wgsl`).
pub fn groups_1d(n: u32) -> (u32, u32) {
    let groups = n.div_ceil(256).max(1);
    let x = groups.min(65_535);
    (x, groups.div_ceil(x))
}

/// A mappable buffer of at least `bytes` (rounded up to 16) to copy GPU results into.
pub fn staging(device: &wgpu::Device, label: &str, bytes: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16).next_multiple_of(16),
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// Map `buffer` (MAP_READ) after the queue has finished, and return its bytes.
pub fn read_back(
    ctx: &crate::GpuContext,
    buffer: &wgpu::Buffer,
    bytes: u64,
) -> Result<Vec<u8>, RenderError> {
    let slice = buffer.slice(0..bytes);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait()?;
    rx.recv()
        .map_err(|e| RenderError::Gpu(e.to_string()))?
        .map_err(|e| RenderError::Gpu(format!("read-back failed: {e}")))?;
    let data = slice
        .get_mapped_range()
        .map_err(|e| RenderError::Gpu(format!("read-back failed: {e}")))?
        .to_vec();
    buffer.unmap();
    Ok(data)
}

/// Copy the first `bytes` of `buffer` (COPY_SRC) to a staging buffer and read them back.
pub fn copy_and_read(
    ctx: &crate::GpuContext,
    buffer: &wgpu::Buffer,
    bytes: u64,
) -> Result<Vec<u8>, RenderError> {
    let size = bytes.max(16).next_multiple_of(16);
    let staging = staging(&ctx.device, "read-back", size);
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, size.min(buffer.size()));
    ctx.queue.submit([encoder.finish()]);
    let mut data = read_back(ctx, &staging, size)?;
    data.truncate(bytes as usize);
    Ok(data)
}
