# std_msgs/msg/MultiArrayLayout
MultiArrayDimension[] dim
uint32 data_offset
