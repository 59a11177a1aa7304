//! Shared by the GAN benchmarks and probes.

/// On-CPU seconds of all threads of this process (sum of `/proc/self/task/*/schedstat`, ns), so
/// a shared, loaded box does not inflate the numbers the way wall time does. Rayon's workers live
/// for the whole process, so no exited thread's time is lost between two readings.
pub fn process_cpu_s() -> f64 {
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return f64::NAN;
    };
    dir.filter_map(|e| e.ok())
        .filter_map(|e| std::fs::read_to_string(e.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .sum::<f64>()
        * 1e-9
}
