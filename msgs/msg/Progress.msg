# Training progress of a learner or distiller, published periodically.
std_msgs/Header header
string node
string task
uint64 steps
uint64 budget_steps
float64 steps_per_sec
float64 success_rate
float64 episodic_return
# Named scalar metrics with CleanRL-style names (losses/qf1_loss, ...).
string[] metric_names
float64[] metric_values
