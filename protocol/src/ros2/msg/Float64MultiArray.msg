# std_msgs/msg/Float64MultiArray
MultiArrayLayout layout
float64[] data
