//! Reward trees with hand-derived gradients: [`routing`] (from node logits to the
//! Bradley-Terry loss, the routing penalty and dL/dz, shared by both node kinds), [`simple`]
//! and [`sophisticated`] nodes around it.

pub mod routing;
pub mod simple;
pub mod sophisticated;

pub use simple::{SimpleTree, SimpleTreeGrads};
pub use sophisticated::{SophisticatedTree, SophisticatedTreeGrads};
