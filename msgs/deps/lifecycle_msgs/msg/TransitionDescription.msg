# A transition and the states it leads from and to.
Transition transition
State start_state
State goal_state
