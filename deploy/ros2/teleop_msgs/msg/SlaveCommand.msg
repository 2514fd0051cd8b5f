# Slave actuator command, master to slave, on teleop/<session>/cmd.
# Arrays hold one value per axis, 1 to 6 axes.
uint8 MODE_DISENGAGE=0
uint8 MODE_ENGAGE=1
uint8 PASSIVITY_OBSERVE=0
uint8 PASSIVITY_CONTROL=1
string session # at most 64 characters of [A-Za-z0-9_-]
uint64 seq # one per master tick, from 1
uint64 send_time_ns # master clock at send
uint8 mode # MODE_*
float64[] f_sa # slave actuator force, N
uint8 passivity # PASSIVITY_*: whether the slave's passivity controller acts
float64 energy_in_j # master port: energy into the network so far, J (slave-equivalent)
float64 energy_out_j # master port: energy out of the network so far, J
float64 energy_dissipated_j # master port: taken out by its passivity controller, J
