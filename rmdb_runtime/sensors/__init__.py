"""Sensor side of an interaction: speech recognition and speaker detection (thesis 5.3.4-5.3.6).

Numerics and I/O run in threads; results reach the asyncio loop as events."""
