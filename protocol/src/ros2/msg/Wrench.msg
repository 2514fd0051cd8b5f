# geometry_msgs/msg/Wrench
Vector3 force
Vector3 torque
