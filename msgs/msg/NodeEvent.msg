# A supervisor's report on one node process (published by `crl launch` on
# /crl/launch/events): started, exited (with its status), restarted (from
# its checkpoint, after a backoff) or given up (restarts exhausted: the
# graph stops).
std_msgs/Header header
# The node's executable (learner_node, sim_node, ...).
string node
# started, exited, restarted or gave_up.
string event
# The process id (of the new process for started and restarted).
int32 pid
# How it exited (exited, gave_up): the exit status as the OS reports it.
string status
# Restarts of this node so far.
uint32 restarts
string message
