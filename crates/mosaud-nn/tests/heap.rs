//! `heap::retain_freed_memory`: with glibc's defaults a chain of eager ops on a few-MiB
//! activation faults in fresh pages at every op (1 torch thread); after the call it faults in
//! none. One test in its own binary: the setting is process-wide and cannot be undone.

use tch::{Device, Kind, Tensor};

/// Minor page faults of this process so far.
fn minor_faults() -> i64 {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes one `rusage` into the pointer it is given, which points to a
    // zeroed, properly aligned value that lives across the call.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr()) };
    assert_eq!(rc, 0, "getrusage failed");
    // SAFETY: initialised by the successful call above (and zeroed before it).
    unsafe { usage.assume_init() }.ru_minflt
}

/// Minor faults per run of a critic-ensemble-like chain (three `[10, 537, 256]` layers).
fn faults_per_chain(x: &Tensor, w: &[Tensor]) -> f64 {
    let chain = || {
        let mut h = x.shallow_clone();
        for w in w {
            h = h.bmm(w).layer_norm([256], None::<Tensor>, None::<Tensor>, 1e-6, false).relu();
        }
        h.sum(Kind::Float).double_value(&[])
    };
    for _ in 0..5 {
        chain();
    }
    let before = minor_faults();
    for _ in 0..20 {
        chain();
    }
    (minor_faults() - before) as f64 / 20.0
}

#[test]
fn retained_memory_stops_the_page_faults_of_an_op_chain() {
    tch::set_num_threads(1);
    tch::manual_seed(0);
    let x = Tensor::randn([10, 537, 256], (Kind::Float, Device::Cpu));
    let w: Vec<Tensor> = (0..3).map(|_| Tensor::randn([10, 256, 256], (Kind::Float, Device::Cpu)) * 0.06).collect();
    let default = faults_per_chain(&x, &w);
    assert!(mosaud_nn::heap::retain_freed_memory(), "glibc refused the settings");
    let retained = faults_per_chain(&x, &w);
    eprintln!("minor faults per chain: {default} with glibc's defaults, {retained} retained");
    // Each layer's output is 5.5 MB = 1,343 pages: the defaults fault most of them in anew.
    assert!(default > 1_000.0, "the default allocator no longer faults here ({default} per chain): re-measure");
    assert!(retained < 50.0 && retained * 10.0 < default, "still {retained} faults per chain");
}
