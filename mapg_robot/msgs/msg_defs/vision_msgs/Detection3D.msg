# A 3D detection result: class hypotheses with scores and an oriented box.
std_msgs/Header header
vision_msgs/ObjectHypothesisWithPose[] results
vision_msgs/BoundingBox3D bbox
string id
