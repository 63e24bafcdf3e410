//! airloop-model
