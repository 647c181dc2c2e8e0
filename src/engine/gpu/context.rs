//! Device acquisition, split from the work (as wgpu's `hello_compute`), so
//! tests and tools can hand an engine a device of their own.

use std::sync::{Arc, Mutex};

use crate::error::GpuError;

/// Storage buffers one kernel binds at most (contacts.wgsl binds 17).
pub const STORAGE_BUFFERS_PER_STAGE: u32 = 17;

/// The largest staging buffer a read-back uses (see `GpuContext::read`).
pub const STAGING_LIMIT_BYTES: u64 = 256 << 20;

/// Environment variable: 0 or 1, the state texels (buffers.rs StateTexels)
/// off or on, whatever the adapter.
pub const STATE_TEXELS_VARIABLE: &str = "TALUS_GPU_STATE_TEXELS";

/// `TALUS_GPU_BINDING_LIMIT_BYTES`: a lower storage-binding limit than the
/// adapter's (at least 4096), so that the row tables' split into chunks,
/// which real limits need only past millions of spheres, is tested at
/// small N.
pub const BINDING_LIMIT_VARIABLE: &str = "TALUS_GPU_BINDING_LIMIT_BYTES";

/// Environment variable: seconds a wait for the GPU may take before the
/// device counts as hung (default `DEFAULT_TIMEOUT_S`).
pub const TIMEOUT_VARIABLE: &str = "TALUS_GPU_TIMEOUT_S";
/// Ten minutes: 256 steps of 1e6 spheres on lavapipe take about five.
pub const DEFAULT_TIMEOUT_S: f64 = 600.0;

/// wgpu's instance options from the environment (`WGPU_BACKEND`, ...),
/// less the validation of indirect dispatch arguments, which wgpu does in
/// release builds too: a compute dispatch of its own, with barriers, before
/// each indirect one. The engine's indirect arguments are the Verlet list's
/// rebuild kernels' (integrate.wgsl plan_rebuild), written on the device as
/// either no workgroups or the full sizes the host computed with
/// dispatch::groups, never past the per-dimension limit, so there is nothing
/// to catch, and on lavapipe the check's extra dispatches were a large
/// part of a step (docs/cost-model.md, "Measurements behind code
/// choices"). Not on
/// Windows: without it, D3D12 gives a shader 0 for `num_workgroups`, which
/// the kernels' thread index reads. `WGPU_VALIDATION_INDIRECT_CALL=1` turns
/// it back on.
fn instance_descriptor() -> wgpu::InstanceDescriptor {
    let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle();
    if cfg!(not(windows)) {
        descriptor
            .flags
            .remove(wgpu::InstanceFlags::VALIDATION_INDIRECT_CALL);
    }
    descriptor.with_env()
}

fn wait_timeout_s() -> f64 {
    std::env::var(TIMEOUT_VARIABLE)
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .unwrap_or(DEFAULT_TIMEOUT_S)
}

/// A device and queue, with what is known about the adapter behind them.
#[derive(Clone)]
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    /// Whether the device writes timestamps at compute-pass boundaries
    /// (`GpuEngine::profile`); requested when the adapter offers them.
    pub timestamps: bool,
    /// Whether engines on this device keep their state texels
    /// (buffers.rs StateTexels): on a CPU adapter that can read and write
    /// rgba32 storage textures (a feature the device is then opened with).
    pub state_texels: bool,
    lost: Arc<Mutex<Option<String>>>,
}

/// `TALUS_REQUIRE_GPU`: `1` makes a GPU test without an adapter fail
/// instead of skipping (tests/common); `discrete` also refuses any adapter
/// that is not a discrete GPU (a CPU device such as lavapipe).
pub const REQUIRE_VARIABLE: &str = "TALUS_REQUIRE_GPU";

/// Every adapter wgpu finds on the backends of `WGPU_BACKEND`, one line
/// each: name, backend, device type, driver and the buffer limits it
/// offers.
pub fn list_adapters() -> Vec<String> {
    let instance = wgpu::Instance::new(instance_descriptor());
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
        .iter()
        .map(|a| {
            let (info, limits) = (a.get_info(), a.limits());
            format!(
                "{} ({:?}, {:?}; {} {}): storage binding up to {} B, buffer up to {} B",
                info.name,
                info.backend,
                info.device_type,
                info.driver,
                info.driver_info,
                limits.max_storage_buffer_binding_size,
                limits.max_buffer_size
            )
        })
        .collect()
}

impl GpuContext {
    /// The adapter named by `WGPU_ADAPTER_NAME` (a substring, any case) or
    /// the default high-performance one, on the backends of `WGPU_BACKEND`.
    /// `TALUS_GPU_STATE_TEXELS` (0 or 1) turns the state texels off or on
    /// (on only where the adapter can keep them); unset, a CPU adapter
    /// keeps them.
    pub fn new() -> Result<Self, GpuError> {
        let texels = match std::env::var(STATE_TEXELS_VARIABLE).as_deref() {
            Err(_) => None,
            Ok("0") => Some(false),
            Ok("1") => Some(true),
            Ok(other) => {
                return Err(GpuError::BadSetting {
                    variable: STATE_TEXELS_VARIABLE,
                    value: other.to_string(),
                    fix: "set it to 0 (state in buffers) or 1 (state texels), or unset it",
                })
            }
        };
        if let Ok(value) = std::env::var(super::dispatch::GROUPS_PER_DIMENSION_VARIABLE) {
            match value.parse::<u32>() {
                Ok(most) if (1..=super::dispatch::MAX_GROUPS_PER_DIMENSION).contains(&most) => {
                    super::dispatch::set_groups_per_dimension(most)
                }
                _ => {
                    return Err(GpuError::BadSetting {
                        variable: super::dispatch::GROUPS_PER_DIMENSION_VARIABLE,
                        value,
                        fix: "give a whole number from 1 to 65535, or unset it",
                    })
                }
            }
        }
        pollster::block_on(Self::new_async(texels))
    }

    /// As `new`, with the state texels on or off whatever the adapter
    /// (on only where it can keep them), for tests of both paths: off, the
    /// device is opened without the texels' feature, as on a GPU.
    pub fn new_with_state_texels(on: bool) -> Result<Self, GpuError> {
        pollster::block_on(Self::new_async(Some(on)))
    }

    async fn new_async(texels: Option<bool>) -> Result<Self, GpuError> {
        let instance = wgpu::Instance::new(instance_descriptor());
        let adapter = match std::env::var("WGPU_ADAPTER_NAME") {
            Ok(wanted) => {
                let adapters = instance.enumerate_adapters(wgpu::Backends::all()).await;
                let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
                adapters
                    .into_iter()
                    .find(|a| {
                        a.get_info()
                            .name
                            .to_lowercase()
                            .contains(&wanted.to_lowercase())
                    })
                    .ok_or_else(|| GpuError::NoMatchingAdapter {
                        wanted,
                        available: if names.is_empty() {
                            "none".into()
                        } else {
                            names.join(", ")
                        },
                    })?
            }
            Err(_) => instance
                .request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::HighPerformance,
                    ..Default::default()
                })
                .await
                .map_err(|e| GpuError::NoAdapter {
                    detail: format!(" ({e})"),
                })?,
        };
        Self::from_adapter(&adapter, texels).await
    }

    async fn from_adapter(adapter: &wgpu::Adapter, texels: Option<bool>) -> Result<Self, GpuError> {
        let info = adapter.get_info();
        // A machine whose GPU driver is not visible still offers lavapipe,
        // which the high-performance request then returns: where a real GPU
        // is expected (scripts/gpu-bench), a CPU adapter is an error.
        if std::env::var(REQUIRE_VARIABLE).as_deref() == Ok("discrete")
            && info.device_type != wgpu::DeviceType::DiscreteGpu
        {
            return Err(GpuError::NotDiscrete {
                adapter: format!("{} ({:?}, {:?})", info.name, info.device_type, info.backend),
            });
        }
        let available = adapter.limits();
        if available.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS_PER_STAGE {
            return Err(GpuError::Device {
                adapter: info.name,
                message: format!(
                    "{} storage buffers per shader stage, talus needs {STORAGE_BUFFERS_PER_STAGE}",
                    available.max_storage_buffers_per_shader_stage
                ),
            });
        }
        // Everything the adapter offers for buffers; the defaults would cap a
        // storage binding at 128 MiB even on an 80 GB card.
        let binding_bytes = match std::env::var(BINDING_LIMIT_VARIABLE) {
            Err(_) => available.max_storage_buffer_binding_size,
            Ok(value) => match value.parse::<u64>() {
                Ok(bytes) if bytes >= 4096 => bytes.min(available.max_storage_buffer_binding_size),
                _ => {
                    return Err(GpuError::BadSetting {
                        variable: BINDING_LIMIT_VARIABLE,
                        value,
                        fix: "give a byte count of at least 4096, or unset it",
                    })
                }
            },
        };
        let limits = wgpu::Limits {
            max_storage_buffers_per_shader_stage: STORAGE_BUFFERS_PER_STAGE,
            max_storage_buffer_binding_size: binding_bytes,
            max_buffer_size: available.max_buffer_size,
            // The state textures' rows (buffers.rs StateTexels).
            max_texture_dimension_2d: available.max_texture_dimension_2d,
            ..wgpu::Limits::default()
        };
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        // Read-write storage textures of rgba32 formats are a native
        // feature, adapter by adapter.
        let format_features = wgpu::Features::TEXTURE_ADAPTER_SPECIFIC_FORMAT_FEATURES;
        let read_write = |format| {
            adapter
                .get_texture_format_features(format)
                .flags
                .contains(wgpu::TextureFormatFeatureFlags::STORAGE_READ_WRITE)
        };
        let state_texels = texels.unwrap_or(info.device_type == wgpu::DeviceType::Cpu)
            && adapter.features().contains(format_features)
            && read_write(wgpu::TextureFormat::Rgba32Float)
            && read_write(wgpu::TextureFormat::Rgba32Sint);
        let mut features = wgpu::Features::empty();
        if timestamps {
            features |= wgpu::Features::TIMESTAMP_QUERY;
        }
        if state_texels {
            features |= format_features;
        }
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("talus"),
                required_features: features,
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::Device {
                adapter: info.name.clone(),
                message: e.to_string(),
            })?;
        let lost = Arc::new(Mutex::new(None));
        let flag = lost.clone();
        device.set_device_lost_callback(move |reason, message| {
            *flag.lock().unwrap_or_else(|e| e.into_inner()) =
                Some(format!("{reason:?}: {message}"));
        });
        Ok(GpuContext {
            device,
            queue,
            adapter: info,
            limits,
            timestamps,
            state_texels,
            lost,
        })
    }

    /// "name (backend, device type; driver)", for logs, run metadata and
    /// bench tables: lavapipe's name is its LLVM's, and how fast it runs
    /// depends on its Mesa release (the driver info).
    pub fn describe(&self) -> String {
        let a = &self.adapter;
        let driver = if a.driver_info.is_empty() {
            String::new()
        } else {
            format!("; {}", a.driver_info)
        };
        format!("{} ({:?}, {:?}{driver})", a.name, a.backend, a.device_type)
    }

    /// What talus took from the adapter: the storage-binding and buffer
    /// limits it runs under, whether the state is in texels and the stages
    /// are timed.
    pub fn describe_limits(&self) -> String {
        format!(
            "storage binding {} B, buffer {} B, state {}, timestamps {}",
            self.limits.max_storage_buffer_binding_size,
            self.limits.max_buffer_size,
            if self.state_texels {
                "in texels"
            } else {
                "in buffers"
            },
            if self.timestamps { "on" } else { "off" },
        )
    }

    /// Waits for the queue; an error if the device was lost meanwhile or
    /// does not finish within the timeout (a lost device must not hang).
    pub fn wait(&self) -> Result<(), GpuError> {
        let seconds = wait_timeout_s();
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: Some(std::time::Duration::from_secs_f64(seconds)),
            })
            .map_err(|e| match e {
                wgpu::PollError::Timeout => GpuError::Timeout { seconds },
                other => GpuError::Failed {
                    what: "wait".into(),
                    message: other.to_string(),
                },
            })?;
        match self.lost.lock().unwrap_or_else(|e| e.into_inner()).clone() {
            Some(reason) => Err(GpuError::Lost(reason)),
            None => Ok(()),
        }
    }

    /// Copies the first `size` bytes of each buffer (COPY_SRC, sizes in
    /// multiples of 4) to the host: one submission and one wait for all of
    /// them, or, past `STAGING_LIMIT_BYTES` (or the device's largest buffer),
    /// in rounds of pieces that fit one staging buffer, so that reading back
    /// the state of a run that fills the device needs no second copy of it
    /// on the device.
    pub fn read(&self, buffers: &[(&wgpu::Buffer, u64)]) -> Result<Vec<Vec<u8>>, GpuError> {
        let limit = self.limits.max_buffer_size.min(STAGING_LIMIT_BYTES);
        let sizes: Vec<u64> = buffers.iter().map(|&(_, size)| size).collect();
        let mut parts: Vec<Vec<u8>> = sizes
            .iter()
            .map(|&s| Vec::with_capacity(s as usize))
            .collect();
        for round in read_rounds(&sizes, limit) {
            let bytes = self.read_round(buffers, &round)?;
            for (&(k, _, _), data) in round.iter().zip(bytes) {
                parts[k].extend_from_slice(&data);
            }
        }
        Ok(parts)
    }

    /// One staging buffer for `pieces` (buffer, offset, length) of
    /// `buffers`.
    fn read_round(
        &self,
        buffers: &[(&wgpu::Buffer, u64)],
        pieces: &[(usize, u64, u64)],
    ) -> Result<Vec<Vec<u8>>, GpuError> {
        let total: u64 = pieces.iter().map(|p| p.2.next_multiple_of(8)).sum();
        let failed = |e: &dyn std::fmt::Display| GpuError::Failed {
            what: "readback".into(),
            message: e.to_string(),
        };
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: total.max(8),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self.device.create_command_encoder(&Default::default());
        let mut offsets = Vec::new();
        let mut offset = 0;
        for &(k, source_offset, length) in pieces {
            encoder.copy_buffer_to_buffer(buffers[k].0, source_offset, &staging, offset, length);
            offsets.push((offset, length));
            offset += length.next_multiple_of(8);
        }
        self.queue.submit([encoder.finish()]);
        let slice = staging.slice(..);
        let (sender, receiver) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |result| {
            let _ = sender.send(result);
        });
        self.wait()?;
        receiver
            .recv()
            .map_err(|e| failed(&e))?
            .map_err(|e| failed(&e))?;
        let view = slice.get_mapped_range().map_err(|e| failed(&e))?;
        let parts = offsets
            .iter()
            .map(|&(start, size)| view[start as usize..(start + size) as usize].to_vec())
            .collect();
        drop(view);
        staging.unmap();
        Ok(parts)
    }
}

/// The rounds of a read-back of buffers of `sizes` bytes: pieces (buffer,
/// offset, length) in buffer order, each round's pieces (8-byte aligned in
/// its staging buffer) within `limit` bytes.
fn read_rounds(sizes: &[u64], limit: u64) -> Vec<Vec<(usize, u64, u64)>> {
    let limit = (limit / 8 * 8).max(8);
    let mut rounds: Vec<Vec<(usize, u64, u64)>> = Vec::new();
    let mut used = limit;
    for (k, &size) in sizes.iter().enumerate() {
        let mut offset = 0;
        while offset < size {
            let length = (size - offset).min(limit);
            if used + length.next_multiple_of(8) > limit {
                rounds.push(Vec::new());
                used = 0;
            }
            rounds
                .last_mut()
                .expect("a round was started")
                .push((k, offset, length));
            used += length.next_multiple_of(8);
            offset += length;
        }
    }
    rounds
}

#[cfg(test)]
mod tests {
    use super::*;

    // The environment may ask for the validation back (see
    // instance_descriptor); where it does not, it must be off.
    #[test]
    fn indirect_dispatches_are_not_validated_twice() {
        let asked = std::env::var_os("WGPU_VALIDATION_INDIRECT_CALL").is_some();
        let flags = instance_descriptor().flags;
        if !asked && cfg!(not(windows)) {
            assert!(!flags.contains(wgpu::InstanceFlags::VALIDATION_INDIRECT_CALL));
        }
    }

    #[test]
    fn read_rounds_cover_every_byte_once_in_order_within_the_limit() {
        let sizes = [0, 4, 100, 1000, 12, 64, 0, 4096];
        for limit in [8, 64, 100, 1024, 1 << 20] {
            let rounds = read_rounds(&sizes, limit);
            for round in &rounds {
                let total: u64 = round.iter().map(|p| p.2.next_multiple_of(8)).sum();
                assert!(total <= limit.max(8), "limit {limit}: {round:?}");
            }
            let pieces: Vec<_> = rounds.concat();
            for (k, &size) in sizes.iter().enumerate() {
                let mine: Vec<_> = pieces.iter().filter(|p| p.0 == k).collect();
                let mut next = 0;
                for &&(_, offset, length) in &mine {
                    assert_eq!(offset, next, "limit {limit}, buffer {k}");
                    assert!(length > 0 && offset % 4 == 0);
                    next += length;
                }
                assert_eq!(next, size, "limit {limit}, buffer {k}");
            }
            // Buffers in order.
            assert!(pieces.windows(2).all(|w| w[0].0 <= w[1].0));
        }
        assert_eq!(read_rounds(&sizes, 1 << 20).len(), 1, "all in one round");
    }

    #[test]
    fn the_errors_name_the_variables_this_module_reads() {
        let not_discrete = GpuError::NotDiscrete {
            adapter: "llvmpipe".into(),
        };
        assert!(not_discrete
            .to_string()
            .starts_with(&format!("{REQUIRE_VARIABLE}=discrete")));
        let timeout = GpuError::Timeout { seconds: 1.0 };
        assert!(timeout
            .to_string()
            .contains(&format!("raise {TIMEOUT_VARIABLE})")));
    }
}
