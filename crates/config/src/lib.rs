//! airloop-config
