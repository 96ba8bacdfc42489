//! Built-in scenarios, one file each.
pub mod fission_fusion;
pub mod sea_reconnaissance;
