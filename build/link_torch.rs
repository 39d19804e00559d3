// Shared by the build scripts of the crates whose binaries and tests link libtorch.
//
// The linker drops libtorch_cuda when nothing references it directly (a known behaviour of tch-rs builds), and
// then `--device cuda` finds no GPU. Keep it with --no-as-needed when the libtorch in use has it.
fn link_torch() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    let Ok(libtorch) = std::env::var("LIBTORCH") else { return };
    let lib = std::path::Path::new(&libtorch).join("lib");
    if lib.join("libtorch_cuda.so").exists() {
        println!("cargo:rustc-link-search=native={}", lib.display());
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed,-ltorch_cuda,--as-needed");
    }
}
