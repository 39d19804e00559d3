//! The RL agent: Soft Actor-Critic ([`sac`]) on pbrl's own networks ([`nn`]) and Adam
//! ([`adam`]), the replay buffer D ([`replay`]) that SAC samples and r̂ relabels, and the k-NN
//! state entropy ([`knn`]) that PEBBLE's unsupervised pre-training rewards.

pub mod adam;
pub mod knn;
pub mod nn;
pub mod replay;
pub mod sac;
