//! Declares `cfg(fuzzing)` (set by cargo-fuzz) so that `unexpected_cfgs` stays quiet.
fn main() {
    println!("cargo::rustc-check-cfg=cfg(fuzzing)");
}
