//! # mosaud-data
//!
//! The offline dataset as the learning code consumes it: [`Dataset`], rows of 60-d kitchen
//! observations (goal block included) with actions, rewards and **explicit episode
//! boundaries**, so that skill chunks never cross from one demo into the next.

pub mod dataset;

pub use dataset::{Dataset, DatasetError, FULL_OBS_DIM, AGENT_OBS_DIM, ACTION_DIM};
