# Slave state, slave to master, on teleop/<session>/state.
# Arrays hold one value per axis, 1 to 6 axes, all of the same length.
uint8 MODE_IDLE=0
uint8 MODE_ENGAGED=1
uint8 MODE_SAFE=2
uint8 FAULT_NONE=0
uint8 FAULT_COMMAND_TIMEOUT=1
uint8 FAULT_INVALID_COMMAND=2
uint8 FAULT_NON_FINITE=3
uint8 FAULT_WRONG_SESSION=4
uint8 FAULT_STALE_SEQUENCE=5
uint8 FAULT_FORCE_LIMIT=6
uint8 FAULT_RATE_LIMIT=7
uint8 FAULT_DEVICE=8
uint8 FAULT_PEER_LOST=9
uint8 FAULT_STATE_TIMEOUT=10
uint8 FAULT_DIVERGENCE=11
string session # at most 64 characters of [A-Za-z0-9_-]
uint64 seq # one per slave tick, from 1
uint64 slave_time_ns # slave clock at sampling
uint64 applied_cmd_seq # seq of the command applied this tick, 0 for none
float64[] x_s # slave position, m
float64[] v_s # slave velocity, m/s
float64[] f_e # measured contact force, N
float64[] f_sa_applied # actuator force applied, N
uint8 mode # MODE_*
uint8 fault # FAULT_*
float64 energy_in_j # slave port: energy into the network so far, J
float64 energy_out_j # slave port: energy out of the network so far, J
float64 energy_dissipated_j # slave port: taken out by its passivity controller, J
