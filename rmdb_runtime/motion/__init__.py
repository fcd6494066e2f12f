"""Pure numerics of motion (no asyncio): trajectories, blending, keyframe gestures, ..."""
