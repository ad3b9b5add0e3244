//! The training configuration, saved as `config.json` beside the checkpoints.

use crate::data::CropConfig;
use crate::model::SgnnConfig;

use super::ScheduleConfig;

/// Everything that defines a training run; all randomness flows from `seed`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// The one seed: model initialisation, crop sampling, validation crops.
    pub seed: u64,
    /// Voxel edge the data must have, metres.
    pub voxel_size: f32,
    /// The network.
    pub model: SgnnConfig,
    /// Crops and targets.
    pub crop: CropConfig,
    /// Progressive growing.
    pub schedule: ScheduleConfig,
    /// Crops per batch.
    pub batch_size: usize,
    /// Total iterations.
    pub iterations: usize,
    /// Adam learning rate (β = 0.9, 0.999, ε = 1e-8, no weight decay as SG-NN).
    pub learning_rate: f64,
    /// Learning-rate decay: from iteration `lr_decay_start` the rate falls along a half cosine
    /// to `learning_rate · lr_final_fraction` at `iterations` (a pure function of the
    /// iteration, so a resumed run follows the same schedule). Default 1 (constant, SG-NN's).
    pub lr_final_fraction: f64,
    /// The iteration the decay starts at. Default 0.
    pub lr_decay_start: usize,
    /// Checkpoint every this many iterations (and at the end).
    pub checkpoint_every: usize,
    /// Validate every this many iterations (0 = never).
    pub validate_every: usize,
    /// Fixed validation crops (drawn once from the seed).
    pub validation_crops: usize,
    /// Share of training crops drawn from real scan pairs (scenes without ground truth) when
    /// both real and synthetic scenes are given; 0 = every scene equally likely. Default 0.
    pub real_fraction: f64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig::cpu()
    }
}

impl TrainConfig {
    /// The CPU default: 4 cm voxels, 32×32×64 crops (the paper's 1.28 × 1.28 × 2.56 m crop at half
    /// the resolution, 1/8 the voxels), batch 4, the paper's network and four levels, levels
    /// entering every 1000 iterations (the surface stage at 4000), 8000 iterations. Measured on
    /// the 2-core development machine: 0.27 s per iteration with the dense level only, 0.3–0.7 s
    /// while levels 1–2 enter, ≈ 2.3 s with every level (a trained model keeps more sites than an
    /// untrained one): ≈ 3.9 h in all, the budget of about four hours.
    pub fn cpu() -> TrainConfig {
        TrainConfig {
            seed: 0,
            voxel_size: 0.04,
            model: SgnnConfig::default(),
            crop: CropConfig::default(),
            schedule: ScheduleConfig { level_iterations: 1000, fade: 100, surface_weight: 1.0 },
            batch_size: 4,
            iterations: 8_000,
            learning_rate: 1e-3,
            lr_final_fraction: 1.0,
            lr_decay_start: 0,
            checkpoint_every: 100,
            validate_every: 500,
            validation_crops: 32,
            real_fraction: 0.0,
        }
    }

    /// The paper's sizes: 2 cm, 64×64×128 crops, batch 8, levels every 2000 iterations,
    /// ≈ 43 k iterations (4 epochs of the paper's 85 k crops).
    pub fn paper() -> TrainConfig {
        TrainConfig {
            voxel_size: 0.02,
            crop: CropConfig { dims: [64, 64, 128], ..CropConfig::default() },
            schedule: ScheduleConfig::default(),
            batch_size: 8,
            iterations: 43_000,
            checkpoint_every: 2000,
            validate_every: 2000,
            validation_crops: 64,
            ..TrainConfig::cpu()
        }
    }

    /// A named preset: `cpu` or `paper`.
    pub fn preset(name: &str) -> Option<TrainConfig> {
        match name {
            "cpu" => Some(TrainConfig::cpu()),
            "paper" => Some(TrainConfig::paper()),
            _ => None,
        }
    }

    /// Checks the configuration; the message says what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        self.model.validate()?;
        self.crop.validate()?;
        if self.crop.levels != self.model.levels {
            return Err(format!("crop.levels ({}) must equal model.levels ({})", self.crop.levels, self.model.levels));
        }
        if self.batch_size == 0 || self.batch_size > 255 {
            return Err(format!("batch_size must be 1..=255 (got {})", self.batch_size));
        }
        if self.checkpoint_every == 0 {
            return Err("checkpoint_every must be positive".into());
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(format!("learning_rate must be positive (got {})", self.learning_rate));
        }
        if !(self.lr_final_fraction.is_finite() && self.lr_final_fraction > 0.0 && self.lr_final_fraction <= 1.0) {
            return Err(format!("lr_final_fraction must be in (0, 1] (got {})", self.lr_final_fraction));
        }
        if !(0.0..=1.0).contains(&self.real_fraction) {
            return Err(format!("real_fraction must be in [0, 1] (got {})", self.real_fraction));
        }
        if !(self.voxel_size.is_finite() && self.voxel_size > 0.0) {
            return Err(format!("voxel_size must be positive (got {})", self.voxel_size));
        }
        Ok(())
    }

    /// True if a run trained with `saved` up to iteration `step` may go on with this
    /// configuration and stay on the trajectory it has taken: the same configuration, or one
    /// that differs only in the schedule still ahead (`iterations`, `lr_decay_start`,
    /// `lr_final_fraction`) with the same learning rate at every iteration already run and
    /// iterations left to run.
    pub fn continues(&self, saved: &TrainConfig, step: usize) -> bool {
        if self == saved {
            return true;
        }
        let future = TrainConfig {
            iterations: saved.iterations,
            lr_decay_start: saved.lr_decay_start,
            lr_final_fraction: saved.lr_final_fraction,
            ..self.clone()
        };
        future == *saved && self.iterations > step && (0..step).all(|s| self.learning_rate_at(s) == saved.learning_rate_at(s))
    }

    /// The learning rate of iteration `step` (0-based): constant until `lr_decay_start`, then a
    /// half cosine down to `learning_rate · lr_final_fraction` at the last iteration.
    pub fn learning_rate_at(&self, step: usize) -> f64 {
        let (start, end) = (self.lr_decay_start, self.iterations.max(1));
        if self.lr_final_fraction >= 1.0 || step <= start || end <= start {
            return self.learning_rate;
        }
        let t = ((step - start) as f64 / (end - start) as f64).min(1.0);
        let f = self.lr_final_fraction + (1.0 - self.lr_final_fraction) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos());
        self.learning_rate * f
    }
}
