//! What headless rendering needs from the system, checked before MuJoCo's renderer is made.
//!
//! mujoco-rs opens its offscreen context on the first EGL device that gives one (through
//! glutin, which loads `libEGL.so.1` at run time). Without a display or a GPU that is Mesa's
//! software device (llvmpipe): glvnd's `libEGL.so.1` (Debian `libegl1`) dispatches to Mesa's
//! `libEGL_mesa.so.0` (`libegl-mesa0`), which renders with the `swrast` DRI driver
//! (`libgl1-mesa-dri`). A missing piece is reported here by name with [`INSTALL`], instead of
//! glutin's "EGL was not found" or an empty device list.
//!
//! `MOSAUD_EGL_LIBRARY` replaces the name of the EGL loader that is checked (a test points
//! it at a library that does not exist to see the error).
//!
//! `cargo xtask doctor` checks the same three files (`xtask/src/doctor.rs`, which cannot link
//! this crate: it builds before MuJoCo is installed); keep the lists alike.

use crate::error::RenderError;
use std::ffi::{CStr, CString};
use std::path::PathBuf;

/// The one line that installs everything headless rendering needs (Debian/Ubuntu).
pub const INSTALL: &str = "apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri";

/// The environment variable that replaces the name of the checked EGL loader.
pub const EGL_LIBRARY_VAR: &str = "MOSAUD_EGL_LIBRARY";

/// Mesa's software rasteriser, looked for in the DRI driver folders.
pub const SOFTWARE_DRIVER: &str = "swrast_dri.so";

/// `(library, what it is)` of the shared libraries that must load.
pub fn required_libraries() -> Vec<(String, &'static str)> {
    let egl = std::env::var(EGL_LIBRARY_VAR).unwrap_or_else(|_| "libEGL.so.1".into());
    vec![(egl, "the EGL loader, Debian libegl1"), ("libEGL_mesa.so.0".into(), "Mesa's EGL driver, Debian libegl-mesa0")]
}

/// Loads `name` with `dlopen` and unloads it again; the loader's message on failure.
fn try_load(name: &str) -> Result<(), String> {
    let c = CString::new(name).map_err(|_| format!("`{name}` contains a NUL byte"))?;
    // SAFETY: `c` is a valid C string; a library that loads is closed again right away and no
    // symbol of it is used. Loading runs its initialisers, as the renderer's own load would.
    unsafe {
        let handle = libc::dlopen(c.as_ptr(), libc::RTLD_LAZY | libc::RTLD_LOCAL);
        if handle.is_null() {
            let err = libc::dlerror();
            return Err(if err.is_null() {
                "dlopen failed".into()
            } else {
                CStr::from_ptr(err).to_string_lossy().into_owned()
            });
        }
        libc::dlclose(handle);
    }
    Ok(())
}

/// The folders Mesa looks for DRI drivers in: `LIBGL_DRIVERS_PATH`, then the usual ones.
fn driver_dirs() -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> =
        std::env::var("LIBGL_DRIVERS_PATH").map(|p| std::env::split_paths(&p).collect()).unwrap_or_default();
    let triple = format!("{}-linux-gnu", std::env::consts::ARCH);
    for d in [format!("/usr/lib/{triple}/dri"), "/usr/lib64/dri".into(), "/usr/lib/dri".into()] {
        dirs.push(PathBuf::from(d));
    }
    dirs
}

/// Checks that the EGL loader, Mesa's EGL driver and the software rasteriser are there; the
/// first missing one is a [`RenderError::MissingLibrary`] naming it and [`INSTALL`].
pub fn check_libraries() -> Result<(), RenderError> {
    for (library, purpose) in required_libraries() {
        if let Err(detail) = try_load(&library) {
            return Err(RenderError::MissingLibrary { library, purpose, detail, install: INSTALL });
        }
    }
    let dirs = driver_dirs();
    if !dirs.iter().any(|d| d.join(SOFTWARE_DRIVER).is_file()) {
        let looked: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
        return Err(RenderError::MissingLibrary {
            library: SOFTWARE_DRIVER.into(),
            purpose: "Mesa's software rasteriser, Debian libgl1-mesa-dri",
            detail: format!("not found in {}", looked.join(", ")),
            install: INSTALL,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_library_is_named_with_the_install_line() {
        let e = try_load("libmosaud-no-such-library.so.9").unwrap_err();
        assert!(e.contains("libmosaud-no-such-library.so.9"), "{e}");
        assert!(try_load("libc.so.6").is_ok());
        let err = RenderError::MissingLibrary {
            library: "libEGL.so.1".into(),
            purpose: "the EGL loader, Debian libegl1",
            detail: e,
            install: INSTALL,
        }
        .to_string();
        assert!(err.contains("libEGL.so.1") && err.contains(INSTALL), "{err}");
    }
}
