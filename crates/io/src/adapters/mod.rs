//! Importers for real reader exports, turning them into tagtwin's types.
//!
//! - [`impinj`]: CSV logs of an Impinj Speedway (e.g. R420) recorded with sllurp.
//! - [`adarf`]: experiment folders of the public AdaRF linear-rail dataset.

pub mod adarf;
pub mod impinj;
