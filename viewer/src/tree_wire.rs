//! A tree as it crosses between a Web Worker and the page: a small JSON header (the tree with
//! its nodes' weight vectors emptied, and each one's length) and one flat `Float32Array` of the
//! weights, transferred rather than copied. The page puts the weights back and validates the
//! tree as any tree file ([`RewardTree::from_file`], linear in the tree) instead of parsing the
//! JSON of every node on its own thread. Both workers (the tree loader's and the label tab's)
//! send trees this way.

use ddt_core::format::{NodeSpec, TreeFile};
use ddt_core::RewardTree;
use serde::{Deserialize, Serialize};

/// A tree with its nodes' weight vectors taken out (empty), and how many each had.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// The tree, its node weights emptied.
    pub spec: TreeFile,
    /// Per node: its weights' length in the flat weights.
    pub counts: Vec<usize>,
}

/// `tree` as (header JSON, the nodes' weights one after another).
pub fn encode(tree: RewardTree) -> Result<(String, Vec<f32>), String> {
    let mut spec = tree.into_spec();
    let mut weights = Vec::new();
    let mut counts = Vec::with_capacity(spec.nodes.len());
    for node in &mut spec.nodes {
        let w = match node {
            NodeSpec::Simple { weights, .. } | NodeSpec::Sophisticated { weights, .. } => weights,
        };
        counts.push(w.len());
        weights.append(w);
    }
    let header = serde_json::to_string(&Header { spec, counts }).map_err(|e| e.to_string())?;
    Ok((header, weights))
}

/// The tree [`encode`] took apart, validated again as any tree file.
pub fn decode(header: &str, weights: &[f32]) -> Result<RewardTree, String> {
    assemble(read_header(header)?, weights)
}

/// [`decode`]'s first half: the header's JSON read.
pub fn read_header(header: &str) -> Result<Header, String> {
    serde_json::from_str(header).map_err(|e| format!("tree worker header: {e}"))
}

/// [`decode`]'s second half: the weights put back into the header's nodes, and the tree
/// validated.
pub fn assemble(header: Header, weights: &[f32]) -> Result<RewardTree, String> {
    let Header { mut spec, counts } = header;
    if counts.len() != spec.nodes.len() || counts.iter().sum::<usize>() != weights.len() {
        return Err(format!(
            "tree worker: {} weight counts summing to {} for {} nodes and {} weights",
            counts.len(),
            counts.iter().sum::<usize>(),
            spec.nodes.len(),
            weights.len(),
        ));
    }
    let mut at = 0;
    for (node, &n) in spec.nodes.iter_mut().zip(&counts) {
        let w = match node {
            NodeSpec::Simple { weights, .. } | NodeSpec::Sophisticated { weights, .. } => weights,
        };
        *w = weights[at..at + n].to_vec();
        at += n;
    }
    RewardTree::from_file(spec).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::{decode, encode};
    use ddt_core::RewardTree;

    const CARTPOLE: &str = include_str!("../../shared/tests/fixtures/cartpole_depth2_crl.json");
    const CONV: &str = include_str!("../../shared/tests/fixtures/image_depth1_sophisticated.json");

    #[test]
    fn a_tree_taken_apart_and_put_back_is_the_same_tree() {
        for text in [CARTPOLE, CONV] {
            let tree = RewardTree::from_json(text).unwrap();
            let (header, weights) = encode(tree.clone()).unwrap();
            let back = decode(&header, &weights).unwrap();
            assert_eq!(back.to_json(), tree.to_json());
        }
    }

    #[test]
    fn a_header_that_does_not_fit_its_weights_is_refused() {
        let tree = RewardTree::from_json(CARTPOLE).unwrap();
        let (header, weights) = encode(tree.clone()).unwrap();
        let e = decode(&header, &weights[1..]).unwrap_err();
        assert!(e.contains("weight counts"), "{e}");
        // Weights the reader would refuse are refused again (the page re-validates).
        let mut bad = weights.clone();
        bad[0] = f32::NAN;
        assert!(decode(&header, &bad).is_err());
        assert!(decode("{", &weights)
            .unwrap_err()
            .contains("tree worker header"));
    }
}
