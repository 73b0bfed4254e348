//! The integration tests: each module checks one part of the method against an
//! independent computation (finite differences, exact solutions, published numbers).

mod aerofoil;
mod boundary;
mod eigen;
mod fold;
mod implicit;
mod integrator;
mod no_panic;
mod normal_form;
mod orbit;
mod random_inputs;
mod rom;
mod rom_check;
mod rom_file;
mod rom_model;
mod shift_invert;
mod support;
mod tensor;
mod wing;
mod wing_lco;
