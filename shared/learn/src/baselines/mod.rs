//! The paper's neural baselines without burn: the CNN's forward and hand-derived backward
//! ([`cnn`]), and the MLP's forward ([`mlp`]), so every model the project writes can be
//! evaluated where burn is not (the browser, Python).

pub mod cnn;
pub mod mlp;

pub use cnn::NativeCnn;
pub use mlp::NativeMlp;
