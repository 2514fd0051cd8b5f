//! `teleop-protocol`: the contract between the sites and with the tools that read recordings.
