//! Progressive growing: the loss weight of every hierarchy level by iteration.

/// When each level enters training (SG-NN `get_loss_weights`).
///
/// Level 0 (dense) has weight 1 from the start; level `h` (1 ≤ h < L) and the surface
/// prediction (`h = L`) reach weight 1 at iteration `h · level_iterations`, after a fade-in of
/// `fade` iterations in five equal steps (0.2, 0.4, 0.6, 0.8, then 1). A level whose weight is 0
/// does not run at all.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScheduleConfig {
    /// Iterations between the entries of successive levels. Default 2000 (SG-NN).
    pub level_iterations: usize,
    /// Fade-in window, iterations. Default 100 (SG-NN).
    pub fade: usize,
    /// Weight of the final surface loss once faded in. Default 1.
    pub surface_weight: f32,
}

impl Default for ScheduleConfig {
    fn default() -> Self {
        ScheduleConfig { level_iterations: 2000, fade: 100, surface_weight: 1.0 }
    }
}

impl ScheduleConfig {
    /// Weights `[w_0, …, w_{L−1}, w_surface]` at iteration `iter`.
    pub fn weights(&self, iter: usize, levels: usize) -> Vec<f32> {
        (0..=levels)
            .map(|h| {
                let scale = if h == levels { self.surface_weight } else { 1.0 };
                if h == 0 {
                    return 1.0;
                }
                let full = h.saturating_mul(self.level_iterations);
                let start = full.saturating_sub(self.fade);
                if iter >= full {
                    scale
                } else if iter >= start && self.fade > 0 {
                    let step = self.fade.div_ceil(5).max(1);
                    (((iter - start) / step + 1).min(4) as f32 * 0.2) * scale
                } else {
                    0.0
                }
            })
            .collect()
    }
}
