//! The state of one oedometer stage while it relaxes: its step count, its history of e and
//! what the equilibrium checks found so far. It is data so that a checkpoint taken in the
//! middle of a long stage ([`super::checkpoint::InStage`]) resumes the stage where it was.

use serde::{Deserialize, Serialize};

/// Watches a stage's unbalanced ratio for a stall: no halving of the best ratio over `window`
/// steps (`solver.stall_window_steps`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StallWatch {
    best: f64,
    since: u64,
    window: u64,
}

impl StallWatch {
    pub fn new(window: u64) -> Self {
        Self {
            best: f64::INFINITY,
            since: 0,
            window,
        }
    }

    /// Take the ratio at step `step`; whether the stage has stalled.
    pub fn stalled(&mut self, ratio: f64, step: u64) -> bool {
        if ratio < 0.5 * self.best {
            self.best = ratio;
            self.since = step;
            return false;
        }
        step - self.since >= self.window
    }

    /// Whether it has seen a (finite) ratio.
    fn is_finite(&self) -> bool {
        self.best.is_finite()
    }
}

/// Where a stage stands: what the stepping loop of [`super::oedometer::run_from`] carries from
/// one step to the next besides the scene itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageState {
    /// Steps taken in the stage.
    pub steps: u64,
    /// e at every equilibrium check since the stage's start or its contacts' last stiffening.
    pub e_hist: Vec<f64>,
    /// The last check's unbalanced-force ratio and relative platen-stress error (infinite
    /// before the first check, so a mid-stage checkpoint is taken only after one).
    pub ratio: f64,
    pub stress_err: f64,
    /// The last check's change of e over the window, if the history was long enough for one.
    pub de: Option<f64>,
    /// Deepest contact overlap / thinner thickness seen in the stage.
    pub max_overlap: f64,
    /// Each body's x at the stage's start, m (for its lateral travel).
    pub x_start: Vec<f64>,
    /// The hybrid rule's stall watch, until it switches.
    pub watch: Option<StallWatch>,
    pub conservative_from: Option<u64>,
    pub stiffened_at: Option<u64>,
}

impl StageState {
    /// A stage about to take its first step, from bodies at `x_start`.
    pub fn start(x_start: Vec<f64>, watch: Option<StallWatch>) -> Self {
        Self {
            steps: 0,
            e_hist: Vec::new(),
            ratio: f64::INFINITY,
            stress_err: f64::INFINITY,
            de: None,
            max_overlap: 0.0,
            x_start,
            watch,
            conservative_from: None,
            stiffened_at: None,
        }
    }

    /// Whether every number is finite (what a checkpoint must hold to resume).
    pub fn is_finite(&self) -> bool {
        self.e_hist
            .iter()
            .chain(&self.x_start)
            .chain(self.de.as_ref())
            .chain([&self.ratio, &self.stress_err, &self.max_overlap])
            .all(|x| x.is_finite())
            && self.watch.as_ref().is_none_or(StallWatch::is_finite)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stall_is_a_best_ratio_not_halved_over_the_window() {
        const WINDOW: u64 = 5000;
        let mut w = StallWatch::new(WINDOW);
        // Halving every 500 steps never stalls, however long it goes on.
        let mut r = 1.0;
        for k in 1..=20 {
            r *= 0.45;
            assert!(!w.stalled(r, 500 * k));
        }
        // Then a ratio that falls, but by less than half, stalls WINDOW steps after the last
        // halving and not before.
        let last = 500 * 20;
        for k in 1..=WINDOW / 50 {
            let stalled = w.stalled(r * (1.0 - 1e-3 * k as f64), last + 50 * k);
            assert_eq!(stalled, 50 * k >= WINDOW, "step {}", last + 50 * k);
        }
    }
}
