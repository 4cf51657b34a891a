# One observation of the driven system (simulator or arm) after a step or a reset.
# A driver publishes it on sim/observation; learners and the policy node act on it.
std_msgs/Header header
# Task the driver is running (Meta-World name, e.g. "push").
string task
# Episode counter of the driver and step within the episode (0 = right after reset).
uint32 episode
uint32 step
# The observation vector (39 values for Meta-World).
float64[] observation
# Reward of the step that led here (0 after a reset).
float64 reward
# Meta-World's info["success"] for this step.
bool success
# The episode hit its time limit (bootstrap through it: this is not termination).
bool truncated
bool terminated
