"""Velocity synthesis: the discrete controls B and their rows (controls), the max-min
command (20)-(21) with relaxation, kept contacts, posture step and guard, and the
approach-speed cap stored with every command (approach)."""
