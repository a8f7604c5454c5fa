//! The shaded hand on the GPU, inside egui's own wgpu renderer (the backend
//! eframe runs on): a paint callback whose `prepare` renders the frame's
//! [`Mesh`] into an off-screen colour and depth target (depth-tested, lit,
//! 4× multisampled where the adapter can), and whose `paint` copies that image
//! into the view's rectangle of egui's pass. Nothing outside egui's renderer:
//! no second window, no engine. Mesa's software renderers (lavapipe, llvmpipe)
//! draw it under Xvfb as a GPU does.

use super::mesh::{Mesh, VERTEX_FLOATS};
use eframe::egui_wgpu::{self, CallbackResources, CallbackTrait, ScreenDescriptor};
use eframe::wgpu;
use glam::{Mat4, Vec3};
use std::sync::Arc;

/// The off-screen colour format: the shader writes sRGB-encoded values itself.
const COLOUR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// The depth format.
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Bytes of the uniform block: the matrix, the eye, the light.
const UNIFORM_BYTES: u64 = 16 * 4 + 4 * 4 + 4 * 4;

const SHADER: &str = r"
struct U { view_proj: mat4x4<f32>, eye: vec4<f32>, light: vec4<f32> };
@group(0) @binding(0) var<uniform> u: U;

struct VOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) world: vec3<f32>,
    @location(2) colour: vec4<f32>,
};

fn to_linear(c: vec3<f32>) -> vec3<f32> { return pow(c, vec3<f32>(2.2)); }
fn to_srgb(c: vec3<f32>) -> vec3<f32> { return pow(clamp(c, vec3<f32>(0.0), vec3<f32>(1.0)), vec3<f32>(1.0 / 2.2)); }

@vertex
fn vs_main(@location(0) p: vec3<f32>, @location(1) n: vec3<f32>, @location(2) c: vec4<f32>) -> VOut {
    var out: VOut;
    out.clip = u.view_proj * vec4<f32>(p, 1.0);
    out.normal = n;
    out.world = p;
    out.colour = c;
    return out;
}

@fragment
fn fs_lit(in: VOut) -> @location(0) vec4<f32> {
    if (in.colour.a < 0.5) {
        return vec4<f32>(in.colour.rgb, 1.0);
    }
    var n = normalize(in.normal);
    let v = normalize(u.eye.xyz - in.world);
    // Two-sided: a face seen from behind is lit as its front.
    if (dot(n, v) < 0.0) { n = -n; }
    let l = normalize(u.light.xyz);
    let h = normalize(l + v);
    let base = to_linear(in.colour.rgb);
    let key = max(dot(n, l), 0.0);
    let fill = max(dot(n, -l), 0.0) * 0.25;
    let rim = pow(1.0 - max(dot(n, v), 0.0), 3.0) * 0.15;
    let spec = pow(max(dot(n, h), 0.0), 40.0) * 0.3;
    let lit = base * (0.18 + 0.8 * key + fill) + vec3<f32>(spec + rim);
    return vec4<f32>(to_srgb(lit), 1.0);
}

@group(0) @binding(0) var image: texture_2d<f32>;
@group(0) @binding(1) var image_sampler: sampler;

struct BOut { @builtin(position) clip: vec4<f32>, @location(0) uv: vec2<f32> };

@vertex
fn vs_blit(@builtin(vertex_index) i: u32) -> BOut {
    // One triangle over the whole viewport.
    let x = f32((i << 1u) & 2u);
    let y = f32(i & 2u);
    var out: BOut;
    out.clip = vec4<f32>(x * 2.0 - 1.0, 1.0 - y * 2.0, 0.0, 1.0);
    out.uv = vec2<f32>(x, y);
    return out;
}

@fragment
fn fs_blit_gamma(in: BOut) -> @location(0) vec4<f32> {
    return vec4<f32>(textureSample(image, image_sampler, in.uv).rgb, 1.0);
}

@fragment
fn fs_blit_linear(in: BOut) -> @location(0) vec4<f32> {
    return vec4<f32>(to_linear(textureSample(image, image_sampler, in.uv).rgb), 1.0);
}
";

/// The pipelines, buffers and targets, kept in egui's renderer between frames.
struct Resources {
    lit: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    blit: wgpu::RenderPipeline,
    blit_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    uniforms: wgpu::Buffer,
    uniform_group: wgpu::BindGroup,
    samples: u32,
    vertices: Option<wgpu::Buffer>,
    indices: Option<wgpu::Buffer>,
    lines_buffer: Option<wgpu::Buffer>,
    target: Option<Target>,
}

/// The off-screen image of one size.
struct Target {
    size: [u32; 2],
    colour: wgpu::TextureView,
    resolved: Option<wgpu::TextureView>,
    depth: wgpu::TextureView,
    image_group: wgpu::BindGroup,
}

/// Makes the shaded view available in `render_state`'s renderer (once; later
/// calls do nothing). Until it is, [`SolidView`] draws nothing and the view
/// falls back to egui's painter.
pub fn install(render_state: &egui_wgpu::RenderState) {
    let mut renderer = render_state.renderer.write();
    if renderer.callback_resources.contains::<Resources>() {
        return;
    }
    let device = &render_state.device;
    let samples = if render_state
        .adapter
        .get_texture_format_features(COLOUR)
        .flags
        .sample_count_supported(4)
        && render_state
            .adapter
            .get_texture_format_features(DEPTH)
            .flags
            .sample_count_supported(4)
    {
        4
    } else {
        1
    };
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("phalanx hand"),
        source: wgpu::ShaderSource::Wgsl(SHADER.into()),
    });
    let uniform_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("phalanx hand uniforms"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: wgpu::BufferSize::new(UNIFORM_BYTES),
            },
            count: None,
        }],
    });
    let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("phalanx hand uniforms"),
        size: UNIFORM_BYTES,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let uniform_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("phalanx hand uniforms"),
        layout: &uniform_layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: uniforms.as_entire_binding(),
        }],
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("phalanx hand"),
        bind_group_layouts: &[Some(&uniform_layout)],
        immediate_size: 0,
    });
    let stride = (VERTEX_FLOATS * 4) as u64;
    let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
    let solid = |topology, label| {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: stride,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attributes,
                })],
                compilation_options: wgpu::PipelineCompilationOptions::default(),
            },
            primitive: wgpu::PrimitiveState {
                topology,
                cull_mode: None,
                ..wgpu::PrimitiveState::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            }),
            multisample: wgpu::MultisampleState {
                count: samples,
                mask: !0,
                alpha_to_coverage_enabled: false,
            },
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_lit"),
                targets: &[Some(wgpu::ColorTargetState {
                    format: COLOUR,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
                compilation_options: wgpu::PipelineCompilationOptions::default(),
            }),
            multiview_mask: None,
            cache: None,
        })
    };
    let lit = solid(wgpu::PrimitiveTopology::TriangleList, "phalanx hand solids");
    let lines = solid(wgpu::PrimitiveTopology::LineList, "phalanx hand lines");
    let blit_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("phalanx hand image"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    multisampled: false,
                    sample_type: wgpu::TextureSampleType::Float { filterable: true },
                    view_dimension: wgpu::TextureViewDimension::D2,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
        ],
    });
    let blit_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("phalanx hand image"),
        bind_group_layouts: &[Some(&blit_layout)],
        immediate_size: 0,
    });
    let blit = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("phalanx hand image"),
        layout: Some(&blit_pipeline_layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_blit"),
            buffers: &[],
            compilation_options: wgpu::PipelineCompilationOptions::default(),
        },
        primitive: wgpu::PrimitiveState::default(),
        // egui's pass: no depth, one sample (eframe's default and the tests').
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some(if render_state.target_format.is_srgb() {
                "fs_blit_linear"
            } else {
                "fs_blit_gamma"
            }),
            targets: &[Some(wgpu::ColorTargetState {
                format: render_state.target_format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
            compilation_options: wgpu::PipelineCompilationOptions::default(),
        }),
        multiview_mask: None,
        cache: None,
    });
    let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("phalanx hand image"),
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        ..wgpu::SamplerDescriptor::default()
    });
    renderer.callback_resources.insert(Resources {
        lit,
        lines,
        blit,
        blit_layout,
        sampler,
        uniforms,
        uniform_group,
        samples,
        vertices: None,
        indices: None,
        lines_buffer: None,
        target: None,
    });
}

/// One frame of the shaded view: its mesh and camera, as the paint callback takes them.
pub struct SolidView {
    /// The triangles and lines.
    pub mesh: Arc<Mesh>,
    /// World → clip space (wgpu's depth range, 0 to 1).
    pub view_proj: Mat4,
    /// The camera's position.
    pub eye: Vec3,
    /// Towards the key light.
    pub light: Vec3,
    /// The background (sRGB, 0-1).
    pub background: [f64; 3],
    /// The view's size in physical pixels.
    pub size_px: [u32; 2],
}

/// A buffer of at least `bytes`, reused while large enough.
fn buffer<'a>(
    slot: &'a mut Option<wgpu::Buffer>,
    device: &wgpu::Device,
    bytes: u64,
    usage: wgpu::BufferUsages,
) -> &'a wgpu::Buffer {
    if slot.as_ref().is_some_and(|b| b.size() < bytes) {
        *slot = None;
    }
    slot.get_or_insert_with(|| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("phalanx hand mesh"),
            size: bytes.next_power_of_two().max(4096),
            usage: usage | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    })
}

fn make_target(device: &wgpu::Device, r: &Resources, size: [u32; 2]) -> Target {
    let texture = |format, samples, usage| {
        device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("phalanx hand target"),
                size: wgpu::Extent3d {
                    width: size[0],
                    height: size[1],
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
            .create_view(&wgpu::TextureViewDescriptor::default())
    };
    let sampled = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING;
    let (colour, resolved) = if r.samples > 1 {
        (
            texture(COLOUR, r.samples, wgpu::TextureUsages::RENDER_ATTACHMENT),
            Some(texture(COLOUR, 1, sampled)),
        )
    } else {
        (texture(COLOUR, 1, sampled), None)
    };
    let depth = texture(DEPTH, r.samples, wgpu::TextureUsages::RENDER_ATTACHMENT);
    let image_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("phalanx hand image"),
        layout: &r.blit_layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(resolved.as_ref().unwrap_or(&colour)),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::Sampler(&r.sampler),
            },
        ],
    });
    Target {
        size,
        colour,
        resolved,
        depth,
        image_group,
    }
}

impl CallbackTrait for SolidView {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(r) = resources.get_mut::<Resources>() else {
            return Vec::new();
        };
        let size = [self.size_px[0].max(1), self.size_px[1].max(1)];
        if r.target.as_ref().is_none_or(|t| t.size != size) {
            r.target = Some(make_target(device, r, size));
        }
        let mut u = Vec::with_capacity(24 * 4);
        for f in self
            .view_proj
            .to_cols_array()
            .into_iter()
            .chain(self.eye.extend(1.0).to_array())
            .chain(self.light.extend(0.0).to_array())
        {
            u.extend_from_slice(&f.to_le_bytes());
        }
        queue.write_buffer(&r.uniforms, 0, &u);
        let mesh = &self.mesh;
        let vertex_bytes = Mesh::vertex_bytes(&mesh.vertices);
        let index_bytes = mesh.index_bytes();
        let line_bytes = Mesh::vertex_bytes(&mesh.lines);
        if !vertex_bytes.is_empty() {
            let b = buffer(
                &mut r.vertices,
                device,
                vertex_bytes.len() as u64,
                wgpu::BufferUsages::VERTEX,
            );
            queue.write_buffer(b, 0, &vertex_bytes);
            let b = buffer(
                &mut r.indices,
                device,
                index_bytes.len() as u64,
                wgpu::BufferUsages::INDEX,
            );
            queue.write_buffer(b, 0, &index_bytes);
        }
        if !line_bytes.is_empty() {
            let b = buffer(
                &mut r.lines_buffer,
                device,
                line_bytes.len() as u64,
                wgpu::BufferUsages::VERTEX,
            );
            queue.write_buffer(b, 0, &line_bytes);
        }
        let Some(target) = r.target.as_ref() else {
            return Vec::new();
        };
        let [red, green, blue] = self.background.map(|c| c.clamp(0.0, 1.0));
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("phalanx hand"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &target.colour,
                resolve_target: target.resolved.as_ref(),
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: red,
                        g: green,
                        b: blue,
                        a: 1.0,
                    }),
                    store: wgpu::StoreOp::Store,
                },
                depth_slice: None,
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            ..wgpu::RenderPassDescriptor::default()
        });
        pass.set_bind_group(0, &r.uniform_group, &[]);
        if let (Some(v), Some(i), false) = (&r.vertices, &r.indices, mesh.triangles.is_empty()) {
            pass.set_pipeline(&r.lit);
            pass.set_vertex_buffer(0, v.slice(..vertex_bytes.len() as u64));
            pass.set_index_buffer(
                i.slice(..index_bytes.len() as u64),
                wgpu::IndexFormat::Uint32,
            );
            pass.draw_indexed(0..u32::try_from(mesh.triangles.len()).unwrap_or(0), 0, 0..1);
        }
        if let (Some(l), false) = (&r.lines_buffer, mesh.lines.is_empty()) {
            pass.set_pipeline(&r.lines);
            pass.set_vertex_buffer(0, l.slice(..line_bytes.len() as u64));
            pass.draw(0..u32::try_from(mesh.lines.len()).unwrap_or(0), 0..1);
        }
        drop(pass);
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        let Some(r) = resources.get::<Resources>() else {
            return;
        };
        let Some(target) = &r.target else {
            return;
        };
        pass.set_pipeline(&r.blit);
        pass.set_bind_group(0, &target.image_group, &[]);
        pass.draw(0..3, 0..1);
    }
}

/// Whether `render_state`'s renderer holds the shaded view's pipelines.
pub fn installed(render_state: &egui_wgpu::RenderState) -> bool {
    render_state
        .renderer
        .read()
        .callback_resources
        .contains::<Resources>()
}
