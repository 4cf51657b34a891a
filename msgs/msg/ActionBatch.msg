# Actions for some slots of a batched driver (see ObservationBatch). The
# driver steps those slots once, together, if `batch` is its current batch
# counter and every slot's episode is running; otherwise the message is
# dropped and counted (a repeat of the last answered batch gets the last
# ObservationBatch again).
std_msgs/Header header
# The batch counter of the ObservationBatch this answers.
uint32 batch
# The slots to step, increasing.
uint32[] slots
# Row-major len(slots) x 4: dx, dy, dz, gripper in [-1, 1] for Meta-World.
float64[] actions
# Node that sent it; only the engaged driver's actions are accepted.
string source
