//! Errors that name what they are about: a file, and in it a key or a line,
//! plus what would fix it. Every user-facing failure of the library is one of
//! these, so the binary can print one message and exit with status 2.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a file the problem is.
#[derive(Debug, Clone, PartialEq)]
pub enum Location {
    /// A dotted key path in a TOML file, e.g. `particles.distribution.min_m`.
    Key(String),
    /// A 1-based line in a text file (CSV row, TOML line).
    Line(u64),
    /// The file as a whole.
    File,
}

/// A problem with an input the user gave us.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    pub file: PathBuf,
    pub location: Location,
    pub message: String,
    /// What the user can do about it.
    pub fix: String,
}

impl InputError {
    pub fn new(
        file: &Path,
        location: Location,
        message: impl Into<String>,
        fix: impl Into<String>,
    ) -> Self {
        InputError {
            file: file.to_path_buf(),
            location,
            message: message.into(),
            fix: fix.into(),
        }
    }

    pub fn key(file: &Path, key: &str, message: impl Into<String>, fix: impl Into<String>) -> Self {
        Self::new(file, Location::Key(key.to_string()), message, fix)
    }

    pub fn line(
        file: &Path,
        line: u64,
        message: impl Into<String>,
        fix: impl Into<String>,
    ) -> Self {
        Self::new(file, Location::Line(line), message, fix)
    }
}

/// A TOML parse or type error of `file` (whose contents are `text`) as an
/// input error at its line, quoting that line so the key is named even when
/// the parser's message does not name it.
pub fn toml_error(file: &Path, text: &str, e: &toml::de::Error, fix: &str) -> InputError {
    let (line, quoted) = match e.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
            let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
            let source: String = text[line_start..line_end].trim().chars().take(80).collect();
            (text[..start].matches('\n').count() as u64 + 1, source)
        }
        None => (0, String::new()),
    };
    let message = e.message().trim().replace('\n', " ");
    let message = if quoted.is_empty() {
        message
    } else {
        format!("{message} in `{quoted}`")
    };
    InputError::line(file, line, message, fix)
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = self.file.display();
        match &self.location {
            Location::Key(key) => write!(f, "{file}: key `{key}`: {}", self.message)?,
            Location::Line(line) => write!(f, "{file}:{line}: {}", self.message)?,
            Location::File => write!(f, "{file}: {}", self.message)?,
        }
        if !self.fix.is_empty() {
            write!(f, " (fix: {})", self.fix)?;
        }
        Ok(())
    }
}

impl std::error::Error for InputError {}

/// Failures of the GPU engine, kept whole inside `Error::Gpu` (callers
/// tell a timeout or a run too large for the device from the rest). The
/// variables named are engine::gpu::context's `REQUIRE_VARIABLE` and
/// `TIMEOUT_VARIABLE` (a test there holds them equal).
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no GPU adapter found{detail}; install Mesa's lavapipe (`apt-get install -y mesa-vulkan-drivers libvulkan1`) for a CPU Vulkan device, or use `--engine cpu`")]
    NoAdapter { detail: String },
    #[error("WGPU_ADAPTER_NAME={wanted} matches none of the adapters: {available}")]
    NoMatchingAdapter { wanted: String, available: String },
    #[error("the GPU adapter {adapter} cannot open a device with what talus needs: {message}")]
    Device { adapter: String, message: String },
    #[error("{what} needs {needed} bytes in one buffer, more than the device allows ({limit} bytes); at most {largest_spheres} spheres fit")]
    TooLarge {
        what: String,
        needed: u64,
        limit: u64,
        largest_spheres: u64,
    },
    #[error("the neighbour grid's {cells} cells need {needed} bytes in one buffer, more than the device allows ({limit} bytes): shrink the domain to where the spheres can go, or use larger spheres")]
    TooManyCells { cells: u64, needed: u64, limit: u64 },
    #[error("the state textures of {spheres} spheres need {rows} rows, more than the device's {limit}; at most {largest_spheres} spheres fit")]
    TooManyTexelRows {
        spheres: u64,
        rows: u64,
        limit: u64,
        largest_spheres: u64,
    },
    #[error("TALUS_REQUIRE_GPU=discrete, but the adapter found is {adapter} (fix: install the GPU's Vulkan driver and check `vulkaninfo --summary`, or choose the adapter with WGPU_ADAPTER_NAME)")]
    NotDiscrete { adapter: String },
    #[error("{variable}={value} is not understood (fix: {fix})")]
    BadSetting {
        variable: &'static str,
        value: String,
        fix: &'static str,
    },
    #[error("GPU {what}: {message}")]
    Failed { what: String, message: String },
    #[error("the GPU device was lost: {0}")]
    Lost(String),
    #[error("the GPU did not finish its work within {seconds} s: the device is hung or lost (fix: check the GPU and its driver; on a very slow device raise TALUS_GPU_TIMEOUT_S)")]
    Timeout { seconds: f64 },
}

/// Failures of the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Input(#[from] InputError),
    /// The operating system's error is part of the message, not a
    /// separate cause, so it is printed once.
    #[error("{}: {error} (fix: {})", path.display(), io_fix(error.kind()))]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("GPU engine: {0}")]
    Gpu(#[from] GpuError),
    /// An external program (a reference code) is missing or failed.
    #[error("{program}: {message} (fix: {fix})")]
    Tool {
        program: String,
        message: String,
        fix: String,
    },
    /// The run left DEM's range of validity (engine::safety). `record`
    /// holds what was sampled up to the stop, for a partial series.
    #[error("numerically unsafe, run stopped: {violation}")]
    Unstable {
        violation: crate::record::Violation,
        record: Box<crate::record::RunRecord>,
    },
    /// The machine cannot hold the run.
    #[error("{message} (fix: {fix})")]
    Resources { message: String, fix: String },
    /// Ctrl-C or SIGTERM (`interrupt`): the command stopped at a safe point.
    #[error("interrupted: {what} (fix: {fix})")]
    Interrupted { what: String, fix: String },
    #[error("simulation stopped at t = {time_s:.6} s: {message} (fix: {fix})")]
    Simulation {
        time_s: f64,
        message: String,
        fix: String,
    },
}

impl Error {
    pub fn io(path: &Path, error: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            error,
        }
    }
}

/// What to do about a failed file operation, by its kind.
pub fn io_fix(kind: std::io::ErrorKind) -> &'static str {
    use std::io::ErrorKind::*;
    match kind {
        NotFound => "check the path: the file, or a folder on the way to it, does not exist",
        AlreadyExists => "a file of that name is in the way: remove it, or choose another path",
        PermissionDenied => "check the permissions of the file and its folder",
        NotADirectory => "a part of the path is a file, not a folder: choose another path",
        IsADirectory => "the path is a folder: give a file path",
        StorageFull => "free disk space, or write elsewhere",
        ReadOnlyFilesystem => "write to a writable folder",
        _ => "check the path and the disk",
    }
}

pub type Result<T> = std::result::Result<T, Error>;
