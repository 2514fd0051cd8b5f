# geometry_msgs/msg/WrenchStamped
std_msgs/Header header
Wrench wrench
