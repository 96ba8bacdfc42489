//! Opaque triangle meshes (UAVs, disturbances, the site's collision mesh for inspection) in the same frame buffer
//! as the splats: a raster pass draws them into a mesh layer (shaded colour + camera z), and the splat rasteriser
//! stops blending each pixel at the mesh's depth and composites the mesh behind the splats in front of it.

use bytemuck::{Pod, Zeroable};
use glam::Vec3;
use wgpu::util::DeviceExt;

use crate::camera::Camera;
use crate::context::GpuContext;
use crate::gpu_types::{
    CAMERA_STRIDE, CameraUniform, MESH_DEPTH_FORMAT as DEPTH_FORMAT,
    MESH_LAYER_FORMAT as LAYER_FORMAT,
};
use crate::gpu_util::{self, Binding, Resource};

/// One vertex as the mesh shader reads it (flat shading: normals per face).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct MeshVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub colour: [f32; 3],
}

/// An indexed triangle mesh in the scene frame with one colour.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleMesh {
    pub positions: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub colour: Vec3,
}

impl TriangleMesh {
    /// A regular octahedron (a UAV or disturbance marker) of circumradius `radius` around `centre`.
    pub fn octahedron(centre: Vec3, radius: f32, colour: Vec3) -> Self {
        let p =
            [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z].map(|d| centre + d * radius);
        let triangles = vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        Self {
            positions: p.to_vec(),
            triangles,
            colour,
        }
    }

    /// An axis-aligned box between `min` and `max`.
    pub fn cuboid(min: Vec3, max: Vec3, colour: Vec3) -> Self {
        let c = |x: bool, y: bool, z: bool| {
            Vec3::new(
                if x { max.x } else { min.x },
                if y { max.y } else { min.y },
                if z { max.z } else { min.z },
            )
        };
        let positions = (0..8)
            .map(|i| c(i & 1 != 0, i & 2 != 0, i & 4 != 0))
            .collect();
        let triangles = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        Self {
            positions,
            triangles,
            colour,
        }
    }

    /// Flat-shaded vertices, three per triangle; triangles with an out-of-range index are skipped.
    pub fn vertices(&self) -> Vec<MeshVertex> {
        let mut out = Vec::with_capacity(self.triangles.len() * 3);
        for t in &self.triangles {
            let Some(p) = t
                .iter()
                .map(|&i| self.positions.get(i as usize).copied())
                .collect::<Option<Vec<_>>>()
            else {
                continue;
            };
            let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
            for q in p {
                out.push(MeshVertex {
                    position: q.to_array(),
                    normal: n.to_array(),
                    colour: self.colour.to_array(),
                });
            }
        }
        out
    }
}

/// Meshes uploaded for rendering.
pub struct MeshScene {
    vertices: Option<wgpu::Buffer>,
    count: u32,
}

impl MeshScene {
    pub fn new(ctx: &GpuContext, meshes: &[TriangleMesh]) -> Self {
        let vertices: Vec<MeshVertex> = meshes.iter().flat_map(|m| m.vertices()).collect();
        let buffer = (!vertices.is_empty()).then(|| {
            ctx.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("mesh vertices"),
                    contents: bytemuck::cast_slice(&vertices),
                    usage: wgpu::BufferUsages::VERTEX,
                })
        });
        Self {
            vertices: buffer,
            count: vertices.len() as u32,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }
}

/// The mesh layers of a batch: one array layer per camera, a view of each to draw into and one of the whole array
/// for the rasteriser, and the depth buffer the cameras share in turn.
struct Target {
    layers: wgpu::Texture,
    layer_views: Vec<wgpu::TextureView>,
    array_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
}

pub(crate) struct MeshPass {
    device: wgpu::Device,
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    target: Option<Target>,
}

/// The mesh shader, after the shared constants and `common.wgsl` (its `Camera` struct).
pub fn shader_source() -> String {
    gpu_util::with_common(&[("mesh", include_str!("shaders/mesh.wgsl"))])
        .remove(0)
        .1
}

impl MeshPass {
    pub fn new(ctx: &GpuContext) -> Self {
        let d = &ctx.device;
        let layout = gpu_util::layout(
            d,
            "mesh camera",
            wgpu::ShaderStages::VERTEX_FRAGMENT,
            &[Binding::DynamicUniform],
        );
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("mesh"),
            source: wgpu::ShaderSource::Wgsl(shader_source().into()),
        });
        let pipeline_layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("mesh"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x3];
        let pipeline = d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("mesh"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: size_of::<MeshVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attributes,
                })],
            },
            primitive: wgpu::PrimitiveState {
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Greater),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: LAYER_FORMAT,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let mut pass = Self {
            device: d.clone(),
            pipeline,
            layout,
            target: None,
        };
        pass.ensure_target(ctx, 1, 1, 1);
        pass
    }

    /// Make the mesh layers at least `width` x `height`, `count` of them; true when they were (re)made.
    pub fn ensure_target(&mut self, ctx: &GpuContext, width: u32, height: u32, count: u32) -> bool {
        if let Some(t) = &self.target
            && t.layers.width() >= width
            && t.layers.height() >= height
            && t.layers.depth_or_array_layers() >= count
        {
            return false;
        }
        let (w, h, n) = self.target.as_ref().map_or((width, height, count), |t| {
            (
                t.layers.width().max(width),
                t.layers.height().max(height),
                t.layers.depth_or_array_layers().max(count),
            )
        });
        let make = |label, format, usage, layers| {
            ctx.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: layers,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let layers = make(
            "mesh layers",
            LAYER_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            n,
        );
        let depth = make(
            "mesh depth",
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
            1,
        );
        let layer_views = (0..n)
            .map(|l| {
                layers.create_view(&wgpu::TextureViewDescriptor {
                    dimension: Some(wgpu::TextureViewDimension::D2),
                    base_array_layer: l,
                    array_layer_count: Some(1),
                    ..Default::default()
                })
            })
            .collect();
        let array_view = layers.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let depth_view = depth.create_view(&Default::default());
        self.target = Some(Target {
            layers,
            layer_views,
            array_view,
            depth_view,
        });
        true
    }

    /// All layers, as the rasteriser reads them.
    pub fn layers_view(&self) -> &wgpu::TextureView {
        &self.target.as_ref().expect("mesh target").array_view
    }

    /// Draw `meshes` for every camera of a batch, camera `i` into layer `i` with the uniform at
    /// `i * CAMERA_STRIDE` in `uniforms`.
    pub fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        uniforms: &wgpu::Buffer,
        cameras: &[Camera],
        meshes: &MeshScene,
    ) {
        let Some(vertices) = &meshes.vertices else {
            return;
        };
        let group = gpu_util::bind_group(
            &self.device,
            "mesh camera",
            &self.layout,
            &[Resource::BufferHead(
                uniforms,
                size_of::<CameraUniform>() as u64,
            )],
        );
        let t = self.target.as_ref().expect("mesh target");
        for (i, cam) in cameras.iter().enumerate() {
            let offset = (i as u64 * CAMERA_STRIDE) as u32;
            let (layer, depth) = (&t.layer_views[i], &t.depth_view);
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("mesh"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: layer,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: 0.0,
                            g: 0.0,
                            b: 0.0,
                            a: -1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(0.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_viewport(0.0, 0.0, cam.width as f32, cam.height as f32, 0.0, 1.0);
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &group, &[offset]);
            pass.set_vertex_buffer(0, vertices.slice(..));
            pass.draw(0..meshes.count, 0..1);
        }
    }
}
