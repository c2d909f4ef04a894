//! The empirical read-probability model learned by `calibrate` (being written).
