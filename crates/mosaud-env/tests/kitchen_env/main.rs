//! Integration tests of mosaud-env, in one binary (each test binary links MuJoCo and libtorch,
//! so one file keeps the suite fast). Submodules live in `tests/kitchen_env/`.

mod common;
mod eval;
mod inputs;
mod model;
mod parity;
mod rewards;
mod skill;
