//! `mlcur-sim`: tasks and verification for mlcur models.
//!
//! Not yet built: the planar reacher (issue 4) and the Franka Panda obstacle task in MuJoCo
//! (issue 5) will live here.
#![forbid(unsafe_code)]
