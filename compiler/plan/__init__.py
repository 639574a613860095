"""Planning: the optimal event trajectory and the contingency policy (planner), and the
first contacts of guarded moves from the initial uncertainty (guarded)."""
