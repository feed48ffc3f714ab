//! The RLHF loop on CartPole: the project's PPO acts on the current reward tree, clips of its own
//! episodes are judged by a teacher (B-Pref's simulated ones, or people through an answers
//! file), the tree retrains on the growing labels (ddt-learn's [`ddt_learn::rlhf`]), and the
//! agent goes on. [`config`] says what a run is asked, [`cartpole`] drives its rounds and
//! checkpoints, [`answers`] is the file interface for people, [`service_teacher`] people through
//! the label service, [`record`] what each round
//! writes, [`stats`] the interquartile mean with bootstrap intervals, [`report`] the tables and
//! figure over seeds, [`bundle`] a run as one file for the explorer.

pub mod answers;
pub mod bundle;
pub mod cartpole;
pub mod config;
pub mod record;
pub mod report;
pub mod service_teacher;
pub mod stats;
