#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

/// Where Linux keeps this thread's scheduler statistics: CPU time (ns), wait time, slices.
const SCHEDSTAT: &str = "/proc/thread-self/schedstat";

/// CPU time this thread has used so far, in nanoseconds, from [`SCHEDSTAT`]; `None` where
/// the file is missing or unreadable (not Linux, or schedstats disabled).
pub fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string(SCHEDSTAT).ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Whether the program was run by `cargo bench` (which passes `--bench`; `cargo test
/// --benches` does not) on a system where [`thread_cpu_ns`] works.
pub fn benching() -> bool {
    std::env::args().any(|a| a == "--bench") && thread_cpu_ns().is_some()
}

/// Measures `f`'s CPU time per call and prints one line: the median over 9 rounds, with the
/// minimum and maximum, in microseconds. A round is as many calls as take about 0.5 s of CPU
/// (calibrated over the first 50 ms).
///
/// # Panics
/// If [`thread_cpu_ns`] is `None`; check [`benching`] first.
pub fn median_cpu_ns(name: &str, mut f: impl FnMut()) {
    let now = || thread_cpu_ns().expect("thread CPU time (/proc/thread-self/schedstat)");
    let start = now();
    let mut calls = 0u64;
    while now() - start < 50_000_000 {
        f();
        calls += 1;
    }
    let per_round = (calls * 10).max(1);
    let mut rounds: Vec<f64> = (0..9)
        .map(|_| {
            let t = now();
            for _ in 0..per_round {
                f();
            }
            (now() - t) as f64 / per_round as f64
        })
        .collect();
    rounds.sort_by(f64::total_cmp);
    println!(
        "{name:32} median {:>10.2} us  (min {:.2}, max {:.2}; {per_round} calls/round)",
        rounds[4] / 1e3,
        rounds[0] / 1e3,
        rounds[8] / 1e3
    );
}
