//! airloop-engine
