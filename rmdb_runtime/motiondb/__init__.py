"""The motion database: store, build specification, build, database gestures, the gesture library the daemon plays."""
