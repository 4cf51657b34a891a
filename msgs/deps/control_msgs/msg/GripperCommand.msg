# A gripper gap (m) and the most effort (N) to reach it.
float64 position
float64 max_effort
