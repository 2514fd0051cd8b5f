# Slave actuator command, master to slave, on teleop/<session>/cmd.
# Arrays hold one value per axis, 1 to 6 axes.
uint8 MODE_DISENGAGE=0
uint8 MODE_ENGAGE=1
string session # at most 64 characters of [A-Za-z0-9_-]
uint64 seq # one per master tick, from 1
uint64 send_time_ns # master clock at send
uint8 mode # MODE_*
float64[] f_sa # slave actuator force, N
