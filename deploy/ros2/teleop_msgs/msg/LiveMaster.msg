# The master's plot channel, /live/master: its values downsampled (not a wire message).
# Arrays hold one value per axis. NaN: not known yet; an empty string: no slave state yet.
float64 t_s # master clock since the first tick, s
uint64 seq
float64[] x_m # master position, m
float64[] np_x_s # n_p times the slave position the controller used, m
float64[] f_ma # master actuator force, N
float64[] nf_f_e # n_f times the environment force the controller used, N
float64[] f_h # hand force, N
float64 rtt_ms # round trip of the state used: its command sent to its receipt, ms
float64 period_max_us # longest loop period since the last message, us
float64 state_age_ms # age of the slave state used, ms
string mode
string slave_mode
string slave_fault
string device
uint64 deadlines_skipped # deadlines skipped since the last message
float64 energy_in_j # master port: energy into the network so far, J (slave-equivalent)
float64 energy_out_j # master port: energy out of the network so far, J
float64 energy_dissipated_j # master port: taken out by its passivity controller, J
float64 network_energy_j # both ports' in less out, the slave's as last received, J (NaN before)
