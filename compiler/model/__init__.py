"""The contact model of a task: geometry, the pairs' h and a_i (contact), the realizable
contact states (states), the Petri net (petri) and its reachability (analysis)."""
