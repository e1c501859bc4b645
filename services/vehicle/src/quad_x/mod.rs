//! The conventional X quadrotor of seed 002 (`seeds/rpg-quadrotor-control-math.txt`): its
//! parameters ([`params`]), rotor maps, mixing and saturation ([`rotor`]), plant model and
//! battery ([`dynamics`]), reference inputs by differential flatness with rotor drag
//! ([`flatness`]), and the control cascade with its LQR ([`control`], [`lqr`]).

pub mod control;
pub mod dynamics;
pub mod flatness;
pub mod lqr;
pub mod params;
pub mod rotor;

pub use params::QuadXParams;

#[cfg(test)]
mod tests;
