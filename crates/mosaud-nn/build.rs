//! Compiles `csrc/fp_mode.c`, the flush-to-zero switch of `subnormals`, into a static library.

fn main() {
    println!("cargo::rerun-if-changed=csrc/fp_mode.c");
    cc::Build::new().file("csrc/fp_mode.c").warnings(true).extra_warnings(true).compile("mosaud_nn_fp_mode");
}
