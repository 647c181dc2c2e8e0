//! Which engine runs a scenario: the one decision that `run`, `resume`,
//! `validate` and `sensitivity` share, and the one place that builds an
//! engine from it.

use super::cpu::CpuEngine;
use super::gpu::context::GpuContext;
use super::gpu::GpuEngine;
use super::Engine;
use crate::error::Result;
use crate::scenario::Scenario;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EngineChoice {
    /// The f64 reference engine.
    Cpu,
    /// The wgpu engine (f32); an error when no adapter opens.
    Gpu,
    /// The GPU engine when an adapter opens, else the CPU engine.
    Auto,
}

/// What `Auto` does with an adapter that is a CPU device (lavapipe): one
/// run takes it (a correctness device is still the GPU code), an ensemble's
/// dozens of runs pass it over for the faster CPU engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CpuDevices {
    Take,
    PassOver,
}

/// The engine chosen, with the device a GPU engine will use.
// Made once per run: the size of the GPU variant does not matter.
#[allow(clippy::large_enum_variant)]
pub enum Chosen {
    Cpu,
    Gpu(GpuContext),
}

impl Chosen {
    pub fn name(&self) -> &'static str {
        match self {
            Chosen::Cpu => "cpu",
            Chosen::Gpu(_) => "gpu",
        }
    }
}

/// Decides, and says on stderr what was chosen where it was not asked
/// for: the adapter of a GPU engine, or why `Auto` fell back to the CPU.
pub fn choose(choice: EngineChoice, cpu_devices: CpuDevices) -> Result<Chosen> {
    let chosen = match choice {
        EngineChoice::Cpu => Chosen::Cpu,
        EngineChoice::Gpu => Chosen::Gpu(GpuContext::new()?),
        EngineChoice::Auto => match GpuContext::new() {
            Ok(ctx)
                if cpu_devices == CpuDevices::PassOver
                    && ctx.adapter.device_type == wgpu::DeviceType::Cpu =>
            {
                eprintln!(
                    "talus: the only adapter, {}, is a CPU device: using the CPU engine (--engine gpu runs on it)",
                    ctx.describe()
                );
                Chosen::Cpu
            }
            Ok(ctx) => Chosen::Gpu(ctx),
            Err(e) => {
                eprintln!("talus: {e}; using the CPU engine");
                Chosen::Cpu
            }
        },
    };
    if let Chosen::Gpu(ctx) = &chosen {
        eprintln!("talus: GPU adapter {}", ctx.describe());
    }
    Ok(chosen)
}

/// The engine for `scenario` (a CPU engine runs its parallel loops on the
/// worker pool it is called from).
pub fn open(chosen: Chosen, scenario: &Scenario) -> Result<Box<dyn Engine>> {
    Ok(match chosen {
        Chosen::Cpu => Box::new(CpuEngine::new(scenario)?),
        Chosen::Gpu(ctx) => Box::new(GpuEngine::new(ctx, scenario)?),
    })
}
