//! The explorer: a tree drawn live ([`tree_view`], as much of it as the state's navigation says,
//! with [`tree_camera`]'s zoom and pan), the input it runs on ([`input_panel`]: sliders, the draw
//! pad of [`brush`], CartPole's [`edge_probe`], the Atari frames of [`atari`]) and every node's
//! synthetic trace ([`traces`]); an RLHF loop's rounds one after another ([`loop_panel`]).

pub mod atari;
pub mod brush;
pub mod edge_probe;
pub mod input_panel;
pub mod loop_panel;
pub mod traces;
pub mod tree_camera;
pub mod tree_view;
