//! Learning a reward from preferences (Algorithm 2, lines 6–15): segments cut from episodes
//! ([`segments`]), the query candidates D^cp ([`candidates`]), the preference buffer D^p
//! ([`buffer`]), the teachers who label pairs: B-Pref's scripted ones ([`teacher`]) and a person
//! through the labelling page ([`human`]), the query selectors ([`query`]), the Bradley-Terry
//! reward ensemble r̂ ([`reward`]). One query round over all of them is the loop's
//! (`train::feedback`).

pub mod buffer;
pub mod candidates;
pub mod human;
pub mod query;
pub mod reward;
pub mod segments;
pub mod teacher;
