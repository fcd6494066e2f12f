"""Sensor side of an interaction (thesis 5.3.4-5.3.6): speech recognition and speaker
detection. Numerics and I/O run in threads; results reach the asyncio loop as events."""
