//! Polyak averaging (an exponential moving average of weights): after each update,
//! `avg ← decay · avg + (1 − decay) · current`, parameter by parameter.
//!
//! Pretraining can keep such an average and hand it on instead of the last iterate
//! (`pretrain.ema_decay`); SAC's target critic is the same update with `decay = 1 − τ`.

use tch::nn::VarStore;

/// Moves every variable of `avg` towards the same-named variable of `current`:
/// `avg ← avg + (1 − decay) · (current − avg)` (one `lerp`, no gradient). `decay = 0`
/// copies `current`; `decay = 1` leaves `avg` as it is.
///
/// Contract: both stores come from the same constructor (same names and shapes) and live on
/// the same device. Panics otherwise, naming the variable: that is a programming error.
pub fn polyak_update(avg: &VarStore, current: &VarStore, decay: f64) {
    assert!((0.0..=1.0).contains(&decay), "polyak_update: decay {decay} outside [0, 1]");
    let current = current.variables();
    let avg_vars = avg.variables();
    assert_eq!(avg_vars.len(), current.len(), "polyak_update: the two stores hold different variables");
    tch::no_grad(|| {
        // Elementwise per variable, so the order of the map does not matter.
        for (name, src) in &current {
            let mut dst = avg_vars
                .get(name)
                .unwrap_or_else(|| panic!("polyak_update: `{name}` missing in the average"))
                .shallow_clone();
            assert_eq!(dst.size(), src.size(), "polyak_update: `{name}` has another shape");
            let _ = dst.lerp_(src, 1.0 - decay);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind, Tensor, nn};

    fn store(values: &[f32]) -> VarStore {
        let vs = VarStore::new(Device::Cpu);
        let w = vs.root().var("w", &[values.len() as i64], nn::Init::Const(0.0));
        tch::no_grad(|| {
            let mut w = w;
            w.copy_(&Tensor::from_slice(values));
        });
        vs
    }

    fn values(vs: &VarStore) -> Vec<f32> {
        Vec::try_from(vs.variables()["w"].to_kind(Kind::Float)).unwrap()
    }

    #[test]
    fn moves_by_one_minus_decay() {
        let (avg, cur) = (store(&[0.0, 4.0]), store(&[2.0, 0.0]));
        polyak_update(&avg, &cur, 0.75);
        assert_eq!(values(&avg), vec![0.5, 3.0]);
        polyak_update(&avg, &cur, 0.0);
        assert_eq!(values(&avg), vec![2.0, 0.0], "decay 0 copies");
        let before = values(&cur);
        polyak_update(&cur, &avg, 1.0);
        assert_eq!(values(&cur), before, "decay 1 keeps the average");
    }

    #[test]
    fn converges_to_a_fixed_target() {
        let (avg, cur) = (store(&[1.0]), store(&[0.0]));
        for _ in 0..100 {
            polyak_update(&avg, &cur, 0.9);
        }
        let v = values(&avg)[0];
        assert!((v - 0.9f32.powi(100)).abs() < 1e-6, "{v}");
    }
}
