//! airloop-analysis
