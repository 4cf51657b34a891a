# Describes the offline actor the distiller last published (reliable, transient-local).
std_msgs/Header header
# Transfer that carried the weights, and their SHA-256.
string transfer_id
uint8[32] sha256
# Tasks with a trained head, in head order.
string[] tasks
uint32 version
