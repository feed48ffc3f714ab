//! What a person pressed: the left clip, the right clip, "equally good" or "skip", and which
//! pool clip was on which side. The label a dataset file keeps, P(the pair's `b` is better),
//! follows from both.

use serde::{Deserialize, Serialize};

/// A person's answer about the two clips they saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Answer {
    /// The clip on the left is better.
    Left,
    /// The clip on the right is better.
    Right,
    /// Both equally good.
    Equal,
    /// No answer: the person passed (the pair goes to someone else, never back to them).
    Skip,
}

impl Answer {
    /// The name the API and the database use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Left => "left",
            Self::Right => "right",
            Self::Equal => "equal",
            Self::Skip => "skip",
        }
    }

    /// Reads [`Answer::name`]'s form.
    pub fn parse(s: &str) -> Option<Self> {
        [Self::Left, Self::Right, Self::Equal, Self::Skip]
            .into_iter()
            .find(|a| a.name() == s)
    }

    /// P(`b` is better) given that `b` was on the left when `shown_swapped`; None for a skip.
    pub fn label(self, shown_swapped: bool) -> Option<f32> {
        match (self, shown_swapped) {
            (Self::Left, false) | (Self::Right, true) => Some(0.0),
            (Self::Left, true) | (Self::Right, false) => Some(1.0),
            (Self::Equal, _) => Some(0.5),
            (Self::Skip, _) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_follow_the_side_b_was_shown_on() {
        assert_eq!(Answer::Left.label(false), Some(0.0));
        assert_eq!(Answer::Left.label(true), Some(1.0));
        assert_eq!(Answer::Right.label(false), Some(1.0));
        assert_eq!(Answer::Right.label(true), Some(0.0));
        assert_eq!(Answer::Equal.label(true), Some(0.5));
        assert_eq!(Answer::Skip.label(false), None);
        for a in [Answer::Left, Answer::Right, Answer::Equal, Answer::Skip] {
            assert_eq!(Answer::parse(a.name()), Some(a));
        }
        assert_eq!(Answer::parse("up"), None);
    }
}
