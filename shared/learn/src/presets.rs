//! Hyperparameter presets per environment (`--preset paper|fast`), the input a model declares
//! for a dataset, and each kind's default model and training settings: the one place
//! `ddt-train train` (which then applies its flags), `ddt-train reproduce` and the explorer's
//! label mode take them from.

use ddt_core::format::InputSpec;

use crate::config::{
    CnnRewardConfig, LeafConfig, MlpRewardConfig, ModelConfig, NodeConfig, RewardDdtConfig,
};
use crate::dataset::PreferenceDataset;
use crate::train_config::{model_features, TrainConfig};
use crate::LearnError;

/// Which preset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// Seconds-scale sizes for smoke tests.
    Fast,
    /// The paper's settings.
    Paper,
}

/// Which kind of model a preset is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// A reward tree.
    Ddt,
    /// The MLP baseline.
    Mlp,
    /// The CNN baseline.
    Cnn,
}

/// The preset for an environment: depth, leaves, epochs, batch, learning rate, decay, patience.
pub struct PresetValues {
    /// See [`TrainConfig`] / [`RewardDdtConfig`].
    pub depth: usize,
    /// See [`TrainConfig`] / [`RewardDdtConfig`].
    pub leaves: LeafConfig,
    /// See [`TrainConfig`] / [`RewardDdtConfig`].
    pub epochs: usize,
    /// See [`TrainConfig`] / [`RewardDdtConfig`].
    pub batch_pairs: usize,
    /// See [`TrainConfig`] / [`RewardDdtConfig`].
    pub learning_rate: f64,
    /// See [`TrainConfig`] / [`RewardDdtConfig`].
    pub weight_decay: f32,
    /// See [`TrainConfig`] / [`RewardDdtConfig`].
    pub patience: usize,
}

/// The preset of `environment` for `model`.
pub fn preset_values(environment: &str, preset: Preset, model: ModelKind) -> PresetValues {
    let mut paper = match environment {
        // The reference code: depth 2, CRL R = (0, 1), Adam 1e-3, no decay, <= 50 epochs,
        // patience 10, one pair per step.
        "cartpole" => PresetValues {
            depth: 2,
            leaves: LeafConfig::Classes {
                rewards: vec![0.0, 1.0],
            },
            epochs: 50,
            batch_pairs: 1,
            learning_rate: 1e-3,
            weight_decay: 0.0,
            patience: 10,
        },
        "mnist-0-1" => PresetValues {
            depth: 1,
            leaves: LeafConfig::Interpolation {
                r_min: 0.0,
                r_max: 1.0,
            },
            epochs: 20,
            batch_pairs: 32,
            learning_rate: 1e-3,
            weight_decay: 1e-5,
            patience: 5,
        },
        // The paper's text: Adam 1e-3; the reference's weight decay 1e-5 (0-3) and 1e-6 (0-9).
        "mnist-0-3" => PresetValues {
            depth: 2,
            leaves: LeafConfig::Interpolation {
                r_min: 0.0,
                r_max: 3.0,
            },
            epochs: 30,
            batch_pairs: 32,
            learning_rate: 1e-3,
            weight_decay: 1e-5,
            patience: 5,
        },
        "mnist-0-9" => PresetValues {
            depth: 4,
            leaves: LeafConfig::Interpolation {
                r_min: 0.0,
                r_max: 9.0,
            },
            epochs: 30,
            batch_pairs: 32,
            learning_rate: 1e-3,
            weight_decay: 1e-6,
            patience: 5,
        },
        // The reference's Atari trees: depth 2, IL R = (0, 1), Adam 1e-4, no decay, 100 epochs,
        // 10 pairs per step (the penalty, lambda 0.05, is the experiment's switch: --penalty).
        e if e.starts_with("atari-") => PresetValues {
            depth: 2,
            leaves: LeafConfig::Interpolation {
                r_min: 0.0,
                r_max: 1.0,
            },
            epochs: 100,
            batch_pairs: 10,
            learning_rate: 1e-4,
            weight_decay: 0.0,
            patience: 10,
        },
        _ => PresetValues {
            depth: 2,
            leaves: LeafConfig::Interpolation {
                r_min: 0.0,
                r_max: 1.0,
            },
            epochs: 30,
            batch_pairs: 32,
            learning_rate: 1e-3,
            weight_decay: 0.0,
            patience: 5,
        },
    };
    baseline_settings(environment, model, &mut paper);
    match preset {
        Preset::Paper => paper,
        Preset::Fast => PresetValues {
            epochs: 2,
            batch_pairs: paper.batch_pairs.max(16),
            patience: 2,
            ..paper
        },
    }
}

/// The baselines' own training settings where they differ from the trees' (`paper`).
fn baseline_settings(environment: &str, model: ModelKind, paper: &mut PresetValues) {
    // The reference code's baselines on MNIST: Adam lr 1e-4, weight decay 1e-3, 100 epochs
    // (the CNN; early stopping at the task's patience still ends a plateaued run).
    if model == ModelKind::Cnn && environment.starts_with("mnist") {
        paper.learning_rate = 1e-4;
        paper.weight_decay = 1e-3;
        paper.epochs = 100;
    }
    // T-REX's network: Adam 5e-5, one pair per step, 5 passes.
    if model == ModelKind::Cnn && environment.starts_with("atari-") {
        paper.learning_rate = 5e-5;
        paper.batch_pairs = 1;
        paper.epochs = 5;
    }
}

/// The paper's sophisticated node for Atari frame stacks (the `--conv-*` flags' defaults): a
/// 4-channel 7x7 convolution with stride 2.
pub const CONV_CHANNELS: usize = 4;
/// See [`CONV_CHANNELS`].
pub const CONV_KERNEL: usize = 7;
/// See [`CONV_CHANNELS`].
pub const CONV_STRIDE: usize = 2;

/// A sophisticated node: no padding, LeakyReLU slope 0.01 (PyTorch's default).
pub fn sophisticated_node(out_channels: usize, kernel: usize, stride: usize) -> NodeConfig {
    NodeConfig::Sophisticated {
        out_channels,
        kernel,
        stride,
        padding: 0,
        leaky_relu_slope: 0.01,
    }
}

/// The baseline MLP's hidden widths.
pub const MLP_HIDDEN: [usize; 2] = [16, 16];

/// The default model of `kind` for `dataset`: a tree of the preset's depth and leaves (simple
/// nodes, sophisticated on Atari frame stacks, beta 1 and fixed); the MLP on the model's
/// features; the MNIST CNN on one-channel images and T-REX's on frame stacks, sized to the
/// dataset's images. A CNN on feature observations is a configuration error.
pub fn default_model(
    dataset: &PreferenceDataset,
    kind: ModelKind,
    preset: &PresetValues,
) -> Result<ModelConfig, LearnError> {
    let input = input_spec(dataset);
    Ok(match kind {
        ModelKind::Ddt => ModelConfig::Ddt(RewardDdtConfig {
            node: if dataset.meta.environment.starts_with("atari-") {
                sophisticated_node(CONV_CHANNELS, CONV_KERNEL, CONV_STRIDE)
            } else {
                NodeConfig::Simple
            },
            input,
            depth: preset.depth,
            beta: 1.0,
            train_beta: false,
            leaves: preset.leaves.clone(),
        }),
        ModelKind::Mlp => ModelConfig::Mlp(MlpRewardConfig {
            input: model_features(dataset).len(),
            hidden: MLP_HIDDEN.to_vec(),
        }),
        ModelKind::Cnn => {
            let InputSpec::Image {
                channels,
                height,
                width,
                ..
            } = input
            else {
                return Err(LearnError::config(
                    "model",
                    "a CNN on image observations",
                    format!("{} (feature observations)", dataset.meta.environment),
                ));
            };
            let mut c = if channels == 4 {
                CnnRewardConfig::trex()
            } else {
                CnnRewardConfig::mnist()
            };
            (c.channels, c.height, c.width) = (channels, height, width);
            c.shapes()?;
            ModelConfig::Cnn(c)
        }
    })
}

/// The preset's training settings (no routing penalty, seed 0, the automatic gradient).
pub fn default_train(preset: &PresetValues) -> TrainConfig {
    TrainConfig {
        epochs: preset.epochs,
        batch_pairs: preset.batch_pairs,
        learning_rate: preset.learning_rate,
        weight_decay: preset.weight_decay,
        patience: preset.patience,
        penalty_lambda: 0.0,
        seed: 0,
        gradient: Default::default(),
        objective: Default::default(),
    }
}

/// A display range for a feature whose finite values span [`lo`, `hi`]: that span, or, when every
/// value is the same, a margin around it that stays finite and wide enough to be a range in f32
/// (ddt-core refuses `low >= high`): +-1 near zero, +-0.1% of the value far from it, and one
/// step of f32 at the ends of its range (where a wider margin would overflow).
pub fn display_range(lo: f32, hi: f32) -> [f32; 2] {
    if lo < hi {
        return [lo, hi];
    }
    let margin = (lo.abs() * 1e-3).max(1.0);
    let (a, b) = (lo - margin, lo + margin);
    if a.is_finite() && b.is_finite() && a < b {
        [a, b]
    } else if lo > 0.0 {
        [lo.next_down(), lo]
    } else {
        [lo, lo.next_up()]
    }
}

/// The model's input as the exported tree declares it.
pub fn input_spec(dataset: &PreferenceDataset) -> InputSpec {
    let features = model_features(dataset);
    let shape = &dataset.observations.shape;
    if shape.len() == 3 && features.len() == dataset.observations.row_len() {
        return InputSpec::Image {
            channels: shape[0],
            height: shape[1],
            width: shape[2],
            value_range: [0.0, 1.0],
            normalization: None,
        };
    }
    let names: Vec<String> = features
        .iter()
        .map(|&j| {
            dataset
                .meta
                .feature_names
                .get(j)
                .cloned()
                .unwrap_or_else(|| format!("feature_{j}"))
        })
        .collect();
    // Display ranges: CartPole's track and angle with margin; otherwise the data's range.
    let ranges = features
        .iter()
        .zip(&names)
        .map(|(&j, name)| match name.as_str() {
            "cart_position" => [-4.8, 4.8],
            "pole_angle" => [-0.42, 0.42],
            _ => {
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for r in 0..dataset.observations.len() {
                    let v = dataset.observations.row(r)[j];
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
                display_range(lo, hi)
            }
        })
        .collect();
    InputSpec::Features {
        names,
        display_ranges: Some(ranges),
    }
}

#[cfg(test)]
mod tests {
    use super::display_range;

    #[test]
    fn display_range_of_a_constant_feature_is_a_finite_range_around_it() {
        // 1e30 +- 1 is 1e30 again in f32 (the bug: the exported tree then failed ddt-core's
        // check after training); the margin follows the value's size.
        for v in [
            0.0,
            5.0,
            -5.0,
            1e30,
            -1e30,
            3e38,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
        ] {
            let [lo, hi] = display_range(v, v);
            assert!(
                lo.is_finite() && hi.is_finite() && lo < hi,
                "{v}: [{lo}, {hi}]"
            );
            assert!(lo <= v && v <= hi, "{v}: [{lo}, {hi}]");
        }
        assert_eq!(display_range(2.0, 2.0), [1.0, 3.0]);
        assert_eq!(display_range(1e30, 1e30), [1e30 - 1e27, 1e30 + 1e27]);
        assert_eq!(
            display_range(f32::MAX, f32::MAX),
            [f32::MAX.next_down(), f32::MAX]
        );
        assert_eq!(display_range(-1.0, 4.0), [-1.0, 4.0]);
    }
}
