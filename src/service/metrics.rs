//! Counters of the running server and their Prometheus text exposition (`GET /metrics`).

use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};

use super::job::Status;

/// Process-lifetime counters, updated by the workers.
#[derive(Debug, Default)]
pub struct Metrics {
    finished: [AtomicU64; 5],
    segment_steps: AtomicU64,
    /// Solver wall time of finished jobs, microseconds.
    solver_us: AtomicU64,
}

fn index(s: Status) -> usize {
    Status::ALL
        .iter()
        .position(|x| *x == s)
        .expect("every status is listed")
}

/// Gauges read at scrape time.
#[derive(Debug, Clone, Default)]
pub struct Gauges {
    pub queue_depth: usize,
    pub queue_capacity: usize,
    pub running: usize,
    pub workers: usize,
    /// Jobs in the database per status.
    pub stored: Vec<(Status, u64)>,
}

impl Metrics {
    /// A job reached a terminal status.
    pub fn finished(&self, status: Status) {
        self.finished[index(status)].fetch_add(1, Ordering::Relaxed);
    }

    /// A job finished with this much solver work.
    pub fn solver_work(&self, segment_steps: u64, wall_time_s: f64) {
        self.segment_steps
            .fetch_add(segment_steps, Ordering::Relaxed);
        let us = (wall_time_s.max(0.0) * 1e6).round();
        if us.is_finite() {
            self.solver_us.fetch_add(us as u64, Ordering::Relaxed);
        }
    }

    /// Segment-steps per second of solver wall time over the jobs finished since start.
    pub fn segment_steps_per_second(&self) -> f64 {
        let us = self.solver_us.load(Ordering::Relaxed);
        if us == 0 {
            return 0.0;
        }
        self.segment_steps.load(Ordering::Relaxed) as f64 / (us as f64 * 1e-6)
    }

    /// The Prometheus text format (version 0.0.4).
    pub fn render(&self, g: &Gauges) -> String {
        let mut out = String::new();
        let mut gauge = |name: &str, help: &str, value: f64| {
            let _ = writeln!(
                out,
                "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {value}"
            );
        };
        gauge(
            "claydem_queue_depth",
            "Jobs waiting for a worker.",
            g.queue_depth as f64,
        );
        gauge(
            "claydem_queue_capacity",
            "Jobs allowed to wait before submissions get 503.",
            g.queue_capacity as f64,
        );
        gauge(
            "claydem_jobs_running",
            "Jobs being computed now.",
            g.running as f64,
        );
        gauge(
            "claydem_workers",
            "Solver worker threads.",
            g.workers as f64,
        );
        gauge(
            "claydem_solver_segment_steps_per_second",
            "Solver segment-steps per second of solver wall time, jobs finished since start.",
            self.segment_steps_per_second(),
        );
        let _ = writeln!(
            out,
            "# HELP claydem_jobs_finished_total Jobs that reached a terminal status since start.\n\
             # TYPE claydem_jobs_finished_total counter"
        );
        for s in Status::ALL.into_iter().filter(|s| s.is_terminal()) {
            let _ = writeln!(
                out,
                "claydem_jobs_finished_total{{status=\"{}\"}} {}",
                s.as_str(),
                self.finished[index(s)].load(Ordering::Relaxed)
            );
        }
        let _ = writeln!(
            out,
            "# HELP claydem_jobs_stored Jobs in the database by status.\n\
             # TYPE claydem_jobs_stored gauge"
        );
        for s in Status::ALL {
            let n = g
                .stored
                .iter()
                .find(|(x, _)| *x == s)
                .map_or(0, |(_, n)| *n);
            let _ = writeln!(out, "claydem_jobs_stored{{status=\"{}\"}} {n}", s.as_str());
        }
        let _ = writeln!(
            out,
            "# HELP claydem_solver_segment_steps_total Segment-steps computed by finished jobs since start.\n\
             # TYPE claydem_solver_segment_steps_total counter\n\
             claydem_solver_segment_steps_total {}",
            self.segment_steps.load(Ordering::Relaxed)
        );
        let _ = writeln!(
            out,
            "# HELP claydem_solver_seconds_total Solver wall time of finished jobs since start.\n\
             # TYPE claydem_solver_seconds_total counter\n\
             claydem_solver_seconds_total {}",
            self.solver_us.load(Ordering::Relaxed) as f64 * 1e-6
        );
        out
    }
}
