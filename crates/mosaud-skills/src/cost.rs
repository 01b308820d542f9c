//! Analytic cost of a training step, for benchmark reports (fraction of the sgemm floor).

use crate::config::SkillsConfig;

fn chain(input: usize, widths: &[i64], output: usize) -> usize {
    let mut w = input;
    let mut macs = 0;
    for &h in widths.iter().map(|h| *h as usize).collect::<Vec<_>>().iter().chain(std::iter::once(&output)) {
        macs += w * h;
        w = h;
    }
    macs
}

/// Multiply–accumulates of one forward pass over a batch of `b` chunks (matmuls only;
/// this implementation skips the recurrent matmul of the first GRU step, where h = 0).
pub fn forward_macs(c: &SkillsConfig, b: usize) -> usize {
    let (s, a, z, t) = (c.obs_dim, c.action_dim, c.skill_dim, c.horizon);
    let g = c.gru_hidden as usize;
    let obs_out = *c.encoder_obs_hidden.last().expect("validated") as usize;
    let inner = &c.encoder_obs_hidden[..c.encoder_obs_hidden.len() - 1];
    let mut macs = b * t * chain(s, inner, obs_out);
    let mut width = obs_out + a;
    for _ in 0..c.gru_layers {
        macs += 2 * b * t * width * 3 * g; // input projections, both directions
        macs += 2 * b * (t - 1) * g * 3 * g; // recurrent, both directions
        width = 2 * g;
    }
    macs += b * t * 2 * g * 2 * z;
    macs += b * chain(s, &c.prior_hidden, 2 * z);
    macs += b * t * chain(s + z, &c.decoder_hidden, 2 * a);
    macs
}

/// FLOPs of one training step: forward plus a backward of twice its cost, 2 FLOPs per MAC.
pub fn train_step_flops(c: &SkillsConfig, b: usize) -> f64 {
    6.0 * forward_macs(c, b) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_step_is_about_12_gflop() {
        let f = train_step_flops(&SkillsConfig::default(), 256) / 1e9;
        assert!((10.0..14.0).contains(&f), "{f} GFLOP");
    }
}
