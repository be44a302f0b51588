# A 3D, oriented bounding box: center pose and size along the box's own axes.
geometry_msgs/Pose center
geometry_msgs/Vector3 size
