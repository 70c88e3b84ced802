//! Lets the end-to-end tests (which link mlcur-sim) find MuJoCo without LD_LIBRARY_PATH: an rpath to the folder
//! tests/scripts/setup.sh installs it in (set by .cargo/config.toml).

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
