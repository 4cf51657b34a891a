# Published on <node>/transition_event at every step of a transition.
# The time of the event, in nanoseconds.
uint64 timestamp
Transition transition
State start_state
State goal_state
