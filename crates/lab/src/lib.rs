//! airloop-lab
