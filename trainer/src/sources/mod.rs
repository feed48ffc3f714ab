//! Where observations come from before any environment uses them: MNIST digits.

pub mod mnist;
