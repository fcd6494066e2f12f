"""The daemon: composition root, executor, planners, performer, dialogue, selector, control server."""
