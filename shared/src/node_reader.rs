//! [`NodeSpec`]'s reading, by hand: serde's derive reads an internally tagged enum (`"kind":
//! "simple"`) by buffering the whole object first, every weight as a generic number, and only
//! then building the variant (40% of the time a depth-12 file of 6-digit weights takes to read:
//! 172 -> 103 ms natively; with ddt-train's 9-digit weights parsing the numbers dominates, and
//! the bench `read_json` shows both). Here the object's fields are read once, straight into
//! their types, and the variant is chosen at the end; the numbers and the errors are serde's
//! (unknown variant; unknown, duplicate or missing field; a weight's path down to its index).

use std::fmt;

use serde::de::{Deserialize, Deserializer, Error, MapAccess, Visitor};

use crate::format::{Conv2dSpec, NodeSpec};

#[derive(serde::Deserialize)]
#[serde(rename_all = "snake_case")]
enum Kind {
    Simple,
    Sophisticated,
}

#[derive(serde::Deserialize)]
#[serde(field_identifier, rename_all = "snake_case")]
enum Field {
    Kind,
    Weights,
    Bias,
    Conv,
    LeakyReluSlope,
}

/// A simple node's fields (for the message about a sophisticated node's field in one).
const SIMPLE_FIELDS: &[&str] = &["kind", "weights", "bias"];

/// The fields of one node object, as read.
#[derive(Default)]
struct Fields {
    kind: Option<Kind>,
    weights: Option<Vec<f32>>,
    bias: Option<f32>,
    conv: Option<Conv2dSpec>,
    leaky_relu_slope: Option<f32>,
}

/// Sets a field read once; a second one is serde's "duplicate field".
fn once<T, E: Error>(slot: &mut Option<T>, name: &'static str, value: T) -> Result<(), E> {
    if slot.is_some() {
        return Err(E::duplicate_field(name));
    }
    *slot = Some(value);
    Ok(())
}

fn required<T, E: Error>(slot: Option<T>, name: &'static str) -> Result<T, E> {
    slot.ok_or_else(|| E::missing_field(name))
}

impl Fields {
    fn read<'de, A: MapAccess<'de>>(map: &mut A) -> Result<Self, A::Error> {
        let mut f = Self::default();
        while let Some(field) = map.next_key::<Field>()? {
            match field {
                Field::Kind => once(&mut f.kind, "kind", map.next_value()?)?,
                Field::Weights => once(&mut f.weights, "weights", map.next_value()?)?,
                Field::Bias => once(&mut f.bias, "bias", map.next_value()?)?,
                Field::Conv => once(&mut f.conv, "conv", map.next_value()?)?,
                Field::LeakyReluSlope => {
                    once(
                        &mut f.leaky_relu_slope,
                        "leaky_relu_slope",
                        map.next_value()?,
                    )?;
                }
            }
        }
        Ok(f)
    }

    fn into_node<E: Error>(self) -> Result<NodeSpec, E> {
        match required(self.kind, "kind")? {
            Kind::Simple => {
                if self.conv.is_some() {
                    return Err(E::unknown_field("conv", SIMPLE_FIELDS));
                }
                if self.leaky_relu_slope.is_some() {
                    return Err(E::unknown_field("leaky_relu_slope", SIMPLE_FIELDS));
                }
                Ok(NodeSpec::Simple {
                    weights: required(self.weights, "weights")?,
                    bias: required(self.bias, "bias")?,
                })
            }
            Kind::Sophisticated => Ok(NodeSpec::Sophisticated {
                conv: required(self.conv, "conv")?,
                leaky_relu_slope: required(self.leaky_relu_slope, "leaky_relu_slope")?,
                weights: required(self.weights, "weights")?,
                bias: required(self.bias, "bias")?,
            }),
        }
    }
}

struct NodeVisitor;

impl<'de> Visitor<'de> for NodeVisitor {
    type Value = NodeSpec;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a node object (\"kind\": \"simple\" or \"sophisticated\")")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<NodeSpec, A::Error> {
        Fields::read(&mut map)?.into_node()
    }
}

impl<'de> Deserialize<'de> for NodeSpec {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_map(NodeVisitor)
    }
}
