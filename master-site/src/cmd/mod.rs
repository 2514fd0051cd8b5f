//! One file per subcommand of the site itself (the tools' are `teleop-tools`', see
//! [`crate::tools`]).

pub mod run;
