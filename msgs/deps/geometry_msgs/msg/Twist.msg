# Velocity in free space: linear (m/s) and angular (rad/s) parts.
Vector3  linear
Vector3  angular
