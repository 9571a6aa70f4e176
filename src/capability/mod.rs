//! The statistics of production a quality engineer asks for: the process capability and
//! control charts of the measured pieces ([`spc`], with the Western Electric run rules:
//! [`run_rules`]) and the type-1 gauge study of a master
//! ([`gauge`]). Pure arithmetic on values the caller has read; it names no experiment, no
//! synthetic camera and no picture (the pictures of these figures are `render`'s).

pub mod gauge;
pub mod run_rules;
pub mod spc;
