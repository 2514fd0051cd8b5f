# builtin_interfaces/msg/Time
int32 sec
uint32 nanosec
