//! airloop-fit
