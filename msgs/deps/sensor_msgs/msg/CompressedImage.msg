# A compressed image (sensor_msgs/CompressedImage): the sim node's camera
# frames (PNG) on sim/camera/image/compressed, as image_transport's
# "compressed" transport names them.

# Acquisition time and the camera's frame.
std_msgs/Header header

# The encoding of `data`: "png" or "jpeg" (image_transport also writes
# "<pixel format>; png compressed ..." forms).
string format

# The compressed image.
uint8[] data
