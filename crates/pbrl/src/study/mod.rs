//! Analyses beside training: the PPE paper's coverage study on the grid world ([`coverage`]),
//! the statistics the reports and diagnostics use ([`stats`]), and k-means ([`kmeans`]).

pub mod coverage;
pub mod kmeans;
pub mod stats;
