//! Self-supervised training: losses, progressive growing, the training loop, checkpoints.

mod checkpoint;
mod data_source;
mod loss;
mod loss_plot;
mod pixel_font;
mod schedule;
mod train_config;
mod trainer;
mod training_data;

pub use checkpoint::{
    CheckpointError, CheckpointState, checkpoint_step, latest_checkpoint, load_checkpoint, save_checkpoint, save_validated,
};
pub use data_source::DataSource;
pub use loss::{Losses, bce_with_logits, log_transform, sgnn_losses};
pub use loss_plot::{render_curves, write_curves};
pub use schedule::ScheduleConfig;
pub use train_config::TrainConfig;
pub use trainer::{MetricsLine, TrainError, TrainOptions, TrainSummary, read_metrics, train};
pub use training_data::{TrainingData, TrainingDataError};
