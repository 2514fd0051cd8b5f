//! System algorithms: transfer function to state space, interconnection, named-signal
//! connection, linear fractional transformation, minimal realization, structural tests.
