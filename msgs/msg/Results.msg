# The success matrix after learning task `after_task` (row of R_ij), and the running metrics.
std_msgs/Header header
string method
string sequence
uint32 after_task
string[] tasks
# Row-major rows 0..=after_task of R, each len(tasks) long.
float64[] success_matrix
float64 average_success
float64 negative_transfer
float64 forgetting
