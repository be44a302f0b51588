"""The robot -> edge link's bandwidth budget (issue 17 item 2): image_transport's codecs and the relay nodes.

- `codecs`: sensor_msgs/Image <-> sensor_msgs/CompressedImage as image_transport's `compressed` (JPEG / PNG)
  and `compressed_depth_image_transport`'s `compressedDepth` (PNG behind its 12-byte ConfigHeader) plugins
  write and read them, so ROS 2 tools (rqt_image_view, Foxglove, `republish`) read what we send.
- `mapg_robot.nodes.compress_node`: the robot-side compressor / decimator and the edge-side republisher.
"""
