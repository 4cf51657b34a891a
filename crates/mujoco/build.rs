//! Links Debian's libmujoco (2.2.2). The bindings in src/ffi.rs are checked in
//! (see regen-bindings.sh), so no libclang is needed here.
fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_LIB_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_LIB_DIR") {
        println!("cargo:rustc-link-search=native={dir}");
    }
    let found = ["/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib", "/usr/local/lib"]
        .iter()
        .any(|d| std::path::Path::new(d).join("libmujoco.so").exists());
    if !found && std::env::var("MUJOCO_LIB_DIR").is_err() {
        println!(
            "cargo:warning=libmujoco.so not found; install it with `apt-get install libmujoco-dev` \
             (or run scripts/setup.sh), or set MUJOCO_LIB_DIR"
        );
    }
    println!("cargo:rustc-link-lib=dylib=mujoco");
}
