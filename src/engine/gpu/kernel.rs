//! What every kernel family shares: WGSL modules (common.wgsl + the family's
//! file), explicit bind-group layouts and pipelines (their dispatch is in
//! `dispatch`).

use super::buffers::{StateTexels, Texels};
use crate::error::GpuError;

pub const COMMON_WGSL: &str = include_str!("../../../shaders/common.wgsl");

/// Every buffer binding is a storage buffer, parameters included: lavapipe (Mesa
/// 22.3) specializes shaders on the contents of uniform buffers and looks
/// the variant up at every dispatch, which made a step 17 times slower.
/// Textures come only for the state texels (buffers.rs StateTexels), after
/// a family's buffers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Binding {
    Read,
    ReadWrite,
    /// A texture read with textureLoad.
    Texels(wgpu::TextureSampleType),
    /// A storage texture, write-only or read-write.
    StorageTexels(wgpu::TextureFormat, wgpu::StorageTextureAccess),
}

/// How a kernel family uses one of the state textures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TexelUse {
    Read,
    Write,
    ReadWrite,
}

/// The bindings and views of a family's state textures (buffers.rs
/// StateTexels), in binding order after its buffers; each binding follows
/// from its texture's format and its use.
fn texel_bindings<'a>(
    uses: &[(&'a Texels, TexelUse)],
) -> (Vec<Binding>, Vec<&'a wgpu::TextureView>) {
    let binding = |(texels, used): &(&Texels, TexelUse)| {
        let format = texels.texture.format();
        let storage = |access| Binding::StorageTexels(format, access);
        match used {
            TexelUse::Read => Binding::Texels(match format {
                wgpu::TextureFormat::Rgba32Sint => wgpu::TextureSampleType::Sint,
                _ => wgpu::TextureSampleType::Float { filterable: false },
            }),
            TexelUse::Write => storage(wgpu::StorageTextureAccess::WriteOnly),
            TexelUse::ReadWrite => storage(wgpu::StorageTextureAccess::ReadWrite),
        }
    };
    (
        uses.iter().map(binding).collect(),
        uses.iter().map(|(t, _)| &t.view).collect(),
    )
}

/// A kernel file that reads the sphere state through accessors, and its
/// two sets of them: `*_texels.wgsl` reads the state texels (buffers.rs
/// StateTexels), `*_buffers.wgsl` the buffers.
pub struct StateKernelSource {
    /// The file's name, the family's label.
    pub name: &'static str,
    pub body: &'static str,
    pub texels: &'static str,
    pub buffers: &'static str,
}

/// The StateKernelSource of shaders/NAME.wgsl.
macro_rules! state_kernel_source {
    ($name:literal) => {
        $crate::engine::gpu::kernel::StateKernelSource {
            name: $name,
            body: include_str!(concat!("../../../shaders/", $name, ".wgsl")),
            texels: include_str!(concat!("../../../shaders/", $name, "_texels.wgsl")),
            buffers: include_str!(concat!("../../../shaders/", $name, "_buffers.wgsl")),
        }
    };
}
pub(crate) use state_kernel_source;

/// A compiled kernel family: one layout shared by its entry points.
pub struct KernelFamily {
    pub layout: wgpu::BindGroupLayout,
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    label: &'static str,
}

impl KernelFamily {
    /// Compiles common.wgsl followed by `source`.
    pub fn new(
        device: &wgpu::Device,
        label: &'static str,
        source: &str,
        bindings: &[Binding],
    ) -> Result<Self, GpuError> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(format!("{COMMON_WGSL}\n{source}").into()),
        });
        let entries: Vec<wgpu::BindGroupLayoutEntry> = bindings
            .iter()
            .enumerate()
            .map(|(k, b)| wgpu::BindGroupLayoutEntry {
                binding: k as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: match *b {
                    Binding::Read | Binding::ReadWrite => wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage {
                            read_only: *b == Binding::Read,
                        },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    Binding::Texels(sample_type) => wgpu::BindingType::Texture {
                        sample_type,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    Binding::StorageTexels(format, access) => wgpu::BindingType::StorageTexture {
                        access,
                        format,
                        view_dimension: wgpu::TextureViewDimension::D2,
                    },
                },
                count: None,
            })
            .collect();
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        check(scope, label)?;
        Ok(KernelFamily {
            layout,
            module,
            pipeline_layout,
            label,
        })
    }

    /// A family over the sphere state: `bindings` (its buffers) and, where
    /// the engine keeps state texels, the textures `uses` picks from them,
    /// with the accessors that read them (else those that read the
    /// buffers, and no textures). Returns the family and the views for
    /// `bind_with_texels`.
    pub fn over_state<'a>(
        device: &wgpu::Device,
        source: StateKernelSource,
        mut bindings: Vec<Binding>,
        texels: Option<&'a StateTexels>,
        uses: impl FnOnce(&'a StateTexels) -> Vec<(&'a Texels, TexelUse)>,
    ) -> Result<(Self, Vec<&'a wgpu::TextureView>), GpuError> {
        let (texel_bindings, views) = texel_bindings(&texels.map_or(vec![], uses));
        bindings.extend(texel_bindings);
        let accessors = match texels {
            Some(_) => source.texels,
            None => source.buffers,
        };
        let code = format!("{}\n{accessors}", source.body);
        Ok((Self::new(device, source.name, &code, &bindings)?, views))
    }

    pub fn pipeline(
        &self,
        device: &wgpu::Device,
        entry: &str,
        constants: &[(&str, f64)],
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: Some(&self.pipeline_layout),
            module: &self.module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                ..Default::default()
            },
            cache: None,
        });
        check(scope, self.label)?;
        Ok(pipeline)
    }

    /// A bind group of `buffers`, in binding order.
    pub fn bind(&self, device: &wgpu::Device, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        self.bind_with_texels(device, buffers, &[])
    }

    /// A bind group of `buffers` then `textures`, in binding order.
    pub fn bind_with_texels(
        &self,
        device: &wgpu::Device,
        buffers: &[&wgpu::Buffer],
        textures: &[&wgpu::TextureView],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .map(|b| b.as_entire_binding())
            .chain(
                textures
                    .iter()
                    .map(|t| wgpu::BindingResource::TextureView(t)),
            )
            .enumerate()
            .map(|(k, resource)| wgpu::BindGroupEntry {
                binding: k as u32,
                resource,
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.label),
            layout: &self.layout,
            entries: &entries,
        })
    }
}

fn check(scope: wgpu::ErrorScopeGuard, label: &str) -> Result<(), GpuError> {
    match pollster::block_on(scope.pop()) {
        None => Ok(()),
        Some(e) => Err(GpuError::Failed {
            what: format!("kernel {label}"),
            message: e.to_string(),
        }),
    }
}
