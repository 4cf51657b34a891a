# The pose of child_frame_id in header.frame_id (what /tf carries).
std_msgs/Header header
string child_frame_id
Transform transform
