//! The paper's explanations, computed once here so the CLI and the browser agree:
//! pixel heatmaps, 2-D routing maps, synthetic traces, leaf usage, feature probes (where along
//! one feature the soft reward peaks) and a text rendering, plus the pictures made of them
//! (colour scales, RGBA thumbnails, the tree's layout).

pub mod color;
mod heatmap;
pub mod layout;
pub mod picture;
pub mod probe;
mod render;
mod routing_map;
mod trace;
mod usage;

pub use heatmap::Heatmap;
pub use routing_map::{RoutingMap, RoutingMapSpec};
pub use trace::{NodeTrace, TraceEntry, TRACE_TARGETS};
pub use usage::LeafUsage;
