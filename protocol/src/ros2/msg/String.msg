# std_msgs/msg/String
string data
