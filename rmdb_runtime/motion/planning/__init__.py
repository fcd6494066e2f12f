"""Interruptible motion planning: transitions (thesis 3.5.4), the RRT over any space, the robot's compiled space."""
