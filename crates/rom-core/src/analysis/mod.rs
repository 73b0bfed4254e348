//! What is computed from a model or a ROM: limit cycles, their branches and folds, normal
//! forms, flutter boundaries in two parameters, a ROM's own error estimate, and the full
//! model's limit cycle from a ROM's by harmonic balance.

pub mod boundary;
pub mod cases;
pub mod continuation;
pub mod fold;
pub mod harmonic_balance;
pub mod lco;
pub mod normal_form;
pub mod orbit;
pub mod rom_check;
