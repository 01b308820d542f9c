//! Torch's global settings: seeding its generators and its intra-op thread count.
//! Seeds come from [`mosaud_base::seed::derive_seed`].

/// Seeds libtorch's CPU and CUDA generators.
pub fn seed_torch(seed: u64) {
    // manual_seed takes i64; keep the bit pattern.
    tch::manual_seed(seed as i64);
    if tch::Cuda::is_available() {
        tch::Cuda::manual_seed_all(seed);
    }
}

/// Sets libtorch's intra-op thread count (1 gives bit-identical CPU results run to run).
pub fn set_torch_threads(n: usize) {
    tch::set_num_threads(n.max(1) as i32);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeded_torch_repeats() {
        seed_torch(7);
        let x = tch::Tensor::randn([4], (tch::Kind::Float, tch::Device::Cpu));
        seed_torch(7);
        let y = tch::Tensor::randn([4], (tch::Kind::Float, tch::Device::Cpu));
        assert!(x.equal(&y));
    }
}
