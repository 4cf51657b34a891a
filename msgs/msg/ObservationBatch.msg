# Observations of the environments (slots) of a batched driver after one step
# (or reset) of some of them: the batched driver contract, used by a learner
# that trains on num_envs > 1 copies of the task. One message per step of all
# the slots, so the round trip is paid once per that many env steps. A
# one-environment driver (a real arm) keeps the Observation contract.
std_msgs/Header header
# Task the driver's slots run (Meta-World name).
string task
# The driver's batch counter after this message: the next ActionBatch must carry it.
uint32 batch
# The slots these rows are for, increasing.
uint32[] slots
# Per slot: episode counter and step within the episode (0 = right after reset).
uint32[] episode
uint32[] step
# Width of one observation row.
uint32 obs_dim
# Row-major len(slots) x obs_dim observations.
float64[] observations
# Per slot: reward of the step that led here (0 after a reset), Meta-World's
# info["success"], the time limit hit (bootstrap through it), termination.
float64[] reward
bool[] success
bool[] truncated
bool[] terminated
