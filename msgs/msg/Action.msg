# An action for the current (episode, step) of the driver. A driver steps once per
# accepted action; stale or duplicate (episode, step) pairs are dropped and counted.
std_msgs/Header header
uint32 episode
# The observation step this action answers.
uint32 step
# dx, dy, dz, gripper in [-1, 1] for Meta-World.
float64[] action
# Node that sent it; only the engaged driver's actions are accepted.
string source
