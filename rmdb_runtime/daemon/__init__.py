"""The daemon: composition root and public Runtime API, command handlers, presence, gaze tracker, executor, planners, performer, dialogue, selector, control server."""
