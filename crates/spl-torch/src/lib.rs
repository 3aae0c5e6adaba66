//! libtorch set-up shared by every spl crate that runs a network.
//!
//! It owns what a binary must do before its first tensor operation: load the
//! CUDA backend when the libtorch in use has one ([`cuda`]), flush denormal
//! floats to zero ([`flush_denormals`]; SPEC §9 measured a 20× slower
//! backward pass without it), keep freed memory for reuse
//! ([`alloc::keep_freed_memory`]), and turn the user's `--device
//! auto|cpu|cuda` into a [`tch::Device`] ([`select_device`]). It also reports
//! the versions and the CPU's instruction sets ([`cpu`]) a run record needs.
//! It must not know about images, datasets or models.

pub mod alloc;
pub mod cpu;
pub mod cuda;

use serde::Serialize;

/// The `--device` option of every binary that runs a network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum DeviceChoice {
    /// CUDA when the libtorch in use has it and a GPU is visible, else CPU.
    #[default]
    Auto,
    /// Always the CPU.
    Cpu,
    /// The first CUDA GPU; an error when none can be used.
    Cuda,
}

/// What [`init`] found and chose, for logs and run records.
#[derive(Debug, Clone, Serialize)]
pub struct Runtime {
    /// `cpu` or `cuda:N`.
    pub device: String,
    /// Whether `libtorch_cuda.so` was found and loaded.
    pub cuda_backend_loaded: bool,
    /// Number of CUDA devices visible to libtorch (0 without the backend).
    pub cuda_devices: i64,
    /// Whether denormal floats are flushed to zero on this thread (and the
    /// worker threads it starts).
    pub flush_denormals: bool,
    /// Whether glibc keeps freed blocks for reuse instead of unmapping them
    /// ([`alloc::keep_freed_memory`]).
    pub keeps_freed_memory: bool,
    /// libtorch intra-op threads.
    pub threads: i32,
    /// The tch crate's version.
    pub tch_version: &'static str,
    /// libtorch's version as recorded in its `build-version` file, if any.
    pub libtorch_version: Option<String>,
    /// The libtorch library folder this binary was linked against.
    pub libtorch_lib: Option<&'static str>,
    /// The CPU and the instruction sets that decide which kernels are fast.
    pub cpu: cpu::CpuInfo,
}

/// Prepares libtorch and picks the device. Call once, at the start of `main`,
/// before any tensor is created (worker threads inherit the denormal flags
/// from the thread that starts them). `threads`: libtorch's intra-op threads
/// (`None`: libtorch's choice); 0 is an error.
pub fn init(
    choice: DeviceChoice,
    threads: Option<usize>,
) -> Result<(tch::Device, Runtime), String> {
    check_threads(threads)?;
    let kept = alloc::keep_freed_memory();
    let flushed = flush_denormals();
    let cuda_loaded = match choice {
        DeviceChoice::Cpu => false,
        _ => cuda::load_backend(),
    };
    if let Some(n) = threads {
        tch::set_num_threads(n as i32);
    }
    let device = select_device(choice)?;
    let rt = Runtime {
        device: match device {
            tch::Device::Cuda(i) => format!("cuda:{i}"),
            _ => "cpu".into(),
        },
        cuda_backend_loaded: cuda_loaded,
        cuda_devices: if cuda_loaded {
            tch::Cuda::device_count()
        } else {
            0
        },
        flush_denormals: flushed,
        keeps_freed_memory: kept,
        threads: tch::get_num_threads(),
        tch_version: TCH_VERSION,
        libtorch_version: libtorch_version(),
        libtorch_lib: option_env!("SPL_LIBTORCH_LIB"),
        cpu: cpu::detect(),
    };
    Ok((device, rt))
}

/// Checks a `--threads` value: at least 1 when given (libtorch aborts on 0).
pub fn check_threads(threads: Option<usize>) -> Result<(), String> {
    match threads {
        Some(0) => Err("--threads 0: the number of CPU threads must be at least 1 \
                        (leave --threads out for libtorch's default, usually the core count)"
            .into()),
        Some(n) if n > i32::MAX as usize => Err(format!("--threads {n}: too many threads")),
        _ => Ok(()),
    }
}

/// The `--threads` option of every binary that runs libtorch, as a clap
/// value parser: a count of at least 1 (0 would make libtorch panic).
/// At most [`spl_core::threads::MAX_THREADS`].
pub fn parse_threads(s: &str) -> Result<usize, String> {
    spl_core::threads::parse(s)
}

/// Turns a [`DeviceChoice`] into a device. `Auto` never fails.
pub fn select_device(choice: DeviceChoice) -> Result<tch::Device, String> {
    match choice {
        DeviceChoice::Cpu => Ok(tch::Device::Cpu),
        DeviceChoice::Auto => Ok(if tch::Cuda::is_available() {
            tch::Device::Cuda(0)
        } else {
            tch::Device::Cpu
        }),
        DeviceChoice::Cuda => {
            if tch::Cuda::is_available() {
                Ok(tch::Device::Cuda(0))
            } else if !cuda::backend_present() {
                Err(
                    "--device cuda: the libtorch this binary uses has no CUDA backend \
                     (libtorch_cuda.so not found); point LIBTORCH or LD_LIBRARY_PATH at a CUDA \
                     build of libtorch 2.11, or use --device cpu"
                        .into(),
                )
            } else {
                Err(
                    "--device cuda: libtorch's CUDA backend is present but no GPU is visible"
                        .into(),
                )
            }
        }
    }
}

/// Sets the x86 FTZ and DAZ flags so denormal floats are treated as zero.
/// Returns whether the flags are set (false on other architectures).
pub fn flush_denormals() -> bool {
    cuda::set_ftz_daz()
}

/// The tch crate's version (pinned exactly in the workspace manifest).
pub const TCH_VERSION: &str = "0.24.0";

/// Fills a run record's torch fields from what [`init`] found: the tch
/// version, the libtorch version and the device.
pub fn fill_record(record: &mut spl_core::record::RunRecord, rt: &Runtime) {
    record.tch = Some(rt.tch_version.to_string());
    record.libtorch = rt.libtorch_version.clone();
    record.device = Some(rt.device.clone());
}

/// The version of the libtorch this process runs with. Neither libtorch's C
/// API as tch binds it nor tch report one, so it is read from the
/// `build-version` file of the libtorch install: the one whose
/// `libtorch_cpu.so` is mapped into this process (`/proc/self/maps`; an
/// `LD_LIBRARY_PATH` can make that another than the one linked at build
/// time), else the one linked at build time.
pub fn libtorch_version() -> Option<String> {
    let read = |lib: &std::path::Path| {
        let v = std::fs::read_to_string(lib.parent()?.join("build-version")).ok()?;
        Some(v.trim().to_string()).filter(|v| !v.is_empty())
    };
    loaded_libtorch_lib()
        .and_then(|lib| read(&lib))
        .or_else(|| read(std::path::Path::new(option_env!("SPL_LIBTORCH_LIB")?)))
}

/// The folder of the `libtorch_cpu.so` mapped into this process, if any.
fn loaded_libtorch_lib() -> Option<std::path::PathBuf> {
    let maps = std::fs::read_to_string("/proc/self/maps").ok()?;
    maps.lines().find_map(|l| {
        let path = std::path::Path::new(l.split_whitespace().nth(5)?);
        let name = path.file_name()?.to_str()?;
        (name == "libtorch_cpu.so" || name.starts_with("libtorch_cpu.so."))
            .then(|| path.parent().map(|p| p.to_path_buf()))
            .flatten()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_falls_back_to_cpu_without_error() {
        let (dev, rt) = init(DeviceChoice::Auto, None).unwrap();
        if !tch::Cuda::is_available() {
            assert_eq!(dev, tch::Device::Cpu);
            assert_eq!(rt.device, "cpu");
        }
        assert!(rt.threads >= 1);
    }

    #[test]
    fn zero_threads_is_a_clear_error() {
        let err = init(DeviceChoice::Cpu, Some(0)).unwrap_err();
        assert!(
            err.contains("--threads 0") && err.contains("at least 1"),
            "{err}"
        );
        assert!(check_threads(Some(1)).is_ok() && check_threads(None).is_ok());
    }

    #[test]
    fn runtime_records_the_cpu() {
        let (_, rt) = init(DeviceChoice::Cpu, None).unwrap();
        assert_eq!(rt.cpu, cpu::detect());
    }

    #[test]
    fn thread_counts_parse_and_zero_is_refused() {
        assert_eq!(parse_threads("3"), Ok(3));
        assert!(parse_threads("0").unwrap_err().contains("at least 1"));
        assert!(parse_threads("x").is_err());
    }

    #[test]
    fn fills_a_records_torch_fields() {
        let (_, rt) = init(DeviceChoice::Cpu, None).unwrap();
        let mut r = spl_core::record::RunRecord::start("spl-test", "0.1.0");
        fill_record(&mut r, &rt);
        assert_eq!(r.tch.as_deref(), Some("0.24.0"));
        assert_eq!(r.device.as_deref(), Some("cpu"));
        // The libtorch the tests link is a 2.11 install with its build-version file.
        assert!(loaded_libtorch_lib().is_some());
        assert!(
            r.libtorch.as_deref().is_some_and(|v| v.starts_with("2.11")),
            "{:?}",
            r.libtorch
        );
    }

    #[test]
    fn cpu_choice_is_cpu() {
        assert_eq!(select_device(DeviceChoice::Cpu).unwrap(), tch::Device::Cpu);
    }

    #[test]
    fn cuda_choice_errors_clearly_without_gpu() {
        if !tch::Cuda::is_available() {
            let err = select_device(DeviceChoice::Cuda).unwrap_err();
            assert!(err.contains("--device cuda"), "{err}");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn denormals_are_flushed_in_libtorch_ops() {
        assert!(flush_denormals());
        // 1e-40 is a denormal f32; with DAZ it reads as zero, so x * 1 == 0.
        let t = tch::Tensor::from_slice(&[1e-40f32]) * 1.0;
        let v: Vec<f32> = Vec::try_from(t).unwrap();
        assert_eq!(v[0], 0.0);
    }
}
