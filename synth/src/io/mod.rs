//! Reading and writing systems as JSON files (the format users bring from MATLAB or
//! python-control).

pub mod system_file;
