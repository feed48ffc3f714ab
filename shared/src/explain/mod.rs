//! The paper's explanations, computed once here so the CLI and the browser agree:
//! pixel heatmaps, 2-D routing maps, synthetic traces, leaf usage and a text rendering.

mod heatmap;
mod render;
mod routing_map;
mod trace;
mod usage;

pub use heatmap::Heatmap;
pub use routing_map::{RoutingMap, RoutingMapSpec};
pub use trace::{NodeTrace, TraceEntry, TRACE_TARGETS};
pub use usage::LeafUsage;
