# Master site state, on teleop/<session>/master and in recordings.
# Arrays hold one value per axis, 1 to 6 axes, all of the same length.
uint8 MODE_IDLE=0
uint8 MODE_ENGAGED=1
uint8 MODE_FADING=2
uint8 MODE_SAFE=3
uint8 DEVICE_READY=0
uint8 DEVICE_NO_READING=1
uint8 DEVICE_STALE=2
uint8 DEVICE_FAULT=3
uint8 DEVICE_OUTSIDE_WORKSPACE=4
uint8 DEVICE_NOT_ENABLED=5
string session # at most 64 characters of [A-Za-z0-9_-]
uint64 seq # master tick, from 1
uint64 master_time_ns # master clock at the tick
float64[] x_m # master position, m
float64[] f_h # hand force, N
float64[] f_ma # master actuator force, N
uint8 mode # MODE_*
teleop_msgs/SlaveState[<=1] slave_state # the slave state used, empty before the first
uint64 slave_state_age_ns # time since that slave state was received, master clock
uint8 device # DEVICE_*: what the master device's reading said at the tick
uint8 device_axis # the axis DEVICE_OUTSIDE_WORKSPACE names, 0 otherwise
bool peer_alive # the slave's liveliness token was present
uint32 deadlines_skipped # deadlines skipped just before this tick (caught up over)
bool stopping # the loop was asked to stop by this tick (it fades out and disengages)
float64 energy_in_j # master port: energy into the network so far, J (slave-equivalent)
float64 energy_out_j # master port: energy out of the network so far, J
float64 energy_dissipated_j # master port: taken out by its passivity controller, J
