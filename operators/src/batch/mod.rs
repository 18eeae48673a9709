//! Event batching for speed estimators (paper section 3.3).
pub mod adaptive;
