//! `teleop-synth`: design, reduce, discretize and analyse H∞ teleoperation controllers.

fn main() {
    println!("teleop-synth: under construction");
}
