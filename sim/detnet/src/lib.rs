//! The learned aircraft detector: trained on a site's own labelled frames (`swarmtwin dataset`), exported to the
//! ONNX layout the `onnx:` detector runs, and scored with COCO's average precision.
//!
//! Dependencies point one way: `net` (the network and its decoding) <- `sample` (crops and targets), `loss` <- `train`
//! (Adam, checkpoints) -> `export` (the ONNX graph of `net`, checked against candle); `data` reads datasets
//! for both; `coco` scores boxes against a dataset; `eval` runs an exported model over a dataset into `coco`;
//! `plots` draws the PR curves.

pub mod coco;
pub mod data;
mod error;
pub mod eval;
pub mod export;
pub mod loss;
pub mod net;
pub mod plots;
pub mod sample;
pub mod train;

pub use error::DetError;
pub use net::{Net, NetConfig};
pub use train::{TrainConfig, Trainer};
