//! Compiles the C side of the renderer (csrc/offscreen.c: an EGL context
//! without a window and MuJoCo's mjr_/mjv_ calls, whose large structs stay
//! in C) and links it with libEGL (Debian: libegl-dev) and libmujoco.
fn main() {
    println!("cargo:rerun-if-changed=csrc/offscreen.c");
    cc::Build::new().file("csrc/offscreen.c").warnings(true).flag_if_supported("-std=c11").compile("crl_offscreen");
    println!("cargo:rustc-link-lib=dylib=EGL");
    println!("cargo:rustc-link-lib=dylib=mujoco");
}
