"""deca runtime: the pymunk plant, contact-state monitors, outcomes, scripted runs."""
