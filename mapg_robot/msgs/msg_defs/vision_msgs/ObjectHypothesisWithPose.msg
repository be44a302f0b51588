# An object hypothesis that contains pose information.
vision_msgs/ObjectHypothesis hypothesis
geometry_msgs/PoseWithCovariance pose
