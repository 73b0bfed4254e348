//! What is computed from a model or a ROM: limit cycles, their branches and folds, normal
//! forms, flutter boundaries in two parameters, and a ROM's own error estimate.

pub mod boundary;
pub mod cases;
pub mod continuation;
pub mod fold;
pub mod lco;
pub mod normal_form;
pub mod orbit;
pub mod rom_check;
