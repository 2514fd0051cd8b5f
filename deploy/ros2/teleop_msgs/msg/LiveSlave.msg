# The slave's plot channel, /live/slave: its values downsampled (not a wire message).
# Arrays hold one value per axis. NaN: not known yet.
float64 t_s # slave clock since the first state, s
uint64 seq
float64[] x_s # slave position, m
float64[] f_e # environment force, N
float64[] f_sa_applied # actuator force applied, N
float64 command_age_ms # age of the command the state applied, from its receipt, ms
string mode
string fault
float64 energy_in_j # slave port: energy into the network so far, J
float64 energy_out_j # slave port: energy out of the network so far, J
float64 energy_dissipated_j # slave port: taken out by its passivity controller, J
