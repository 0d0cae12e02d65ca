# A list of transforms, as ROS 2 Jazzy's tf2_msgs/msg/TFMessage defines it.
geometry_msgs/TransformStamped[] transforms
