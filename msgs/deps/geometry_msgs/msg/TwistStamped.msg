# A twist with a reference frame and timestamp (MoveIt Servo's command type).
std_msgs/Header header
Twist twist
