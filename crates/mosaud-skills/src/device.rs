//! Parsing the `device` config key.

use tch::Device;

/// `cpu`, `cuda` (= `cuda:0`) or `cuda:N`; CUDA must be available.
pub fn parse_device(s: &str) -> Result<Device, String> {
    let d = match s {
        "cpu" => return Ok(Device::Cpu),
        "cuda" => 0,
        _ => match s.strip_prefix("cuda:").and_then(|n| n.parse::<usize>().ok()) {
            Some(n) => n,
            None => return Err(format!("unknown device `{s}`: use `cpu`, `cuda` or `cuda:N`")),
        },
    };
    if !tch::Cuda::is_available() {
        return Err(format!("device `{s}` requested but libtorch sees no CUDA device: use `cpu`"));
    }
    Ok(Device::Cuda(d))
}
