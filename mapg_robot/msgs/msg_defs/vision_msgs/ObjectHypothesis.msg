# An object hypothesis that contains no pose information (vision_msgs 4.x, ROS 2 Jazzy).
string class_id
float64 score
