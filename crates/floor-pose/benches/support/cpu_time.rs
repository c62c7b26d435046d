//! A criterion measurement of this thread's CPU time (Linux `/proc/thread-self/schedstat`),
//! so that figures on a shared, loaded machine show the cost on one core rather than the
//! time spent waiting for it. Falls back to wall time where the file is missing.

use std::time::Instant;

use criterion::measurement::{Measurement, ValueFormatter, WallTime};

/// Thread CPU time in nanoseconds.
pub struct CpuTime {
    wall: WallTime,
}

impl Default for CpuTime {
    fn default() -> Self {
        Self { wall: WallTime }
    }
}

fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Where a measurement started.
pub enum Start {
    /// Thread CPU time, nanoseconds.
    Cpu(u64),
    /// Wall clock (no schedstat).
    Wall(Instant),
}

impl Measurement for CpuTime {
    type Intermediate = Start;
    type Value = f64;

    fn start(&self) -> Start {
        match thread_cpu_ns() {
            Some(ns) => Start::Cpu(ns),
            None => Start::Wall(Instant::now()),
        }
    }

    fn end(&self, start: Start) -> f64 {
        match start {
            Start::Cpu(ns) => thread_cpu_ns().map_or(0.0, |end| end.saturating_sub(ns) as f64),
            Start::Wall(t) => t.elapsed().as_nanos() as f64,
        }
    }

    fn add(&self, a: &f64, b: &f64) -> f64 {
        a + b
    }

    fn zero(&self) -> f64 {
        0.0
    }

    fn to_f64(&self, v: &f64) -> f64 {
        *v
    }

    fn formatter(&self) -> &dyn ValueFormatter {
        self.wall.formatter()
    }
}

/// A criterion configured to measure CPU time.
pub fn criterion() -> criterion::Criterion<CpuTime> {
    criterion::Criterion::default().with_measurement(CpuTime::default())
}
