"""The gaze layer follows the speaker (appendix B).

On a new speaker, or when ours is the gaze playing and the speaker moved by more than
min_change_rad, a held gaze toward them goes to the gaze layer. A rule's own GAZE (idle
looks, greetings) is left alone until the speaker changes. Gestures that use the neck
override it on the gesture layer and hand it back when they end.
"""

from __future__ import annotations

import numpy as np

from ..errors import GestureError

GAZE_TRACK_NAME = "GAZE_TRACK"
GAZE_CHANNELS = ("neck_yaw", "neck_pitch", "eye_yaw_l", "eye_yaw_r", "eye_pitch")


class GazeTracker:
    def __init__(self, robot, executor, presence, clock, gaze_config, rate_hz: float):
        self.robot = robot
        self.executor = executor
        self.presence = presence
        self.clock = clock
        self.config = gaze_config
        self.rate_hz = rate_hz

    async def run(self) -> None:
        from ..motion.gaze import eyes_of, gaze_angles, gaze_channel_values
        from ..motion.trajectory import Trajectory

        gc = self.config
        eyes = eyes_of(self.robot)
        channels = self.robot.indices(list(GAZE_CHANNELS))
        last_id, last_angles = None, None
        while True:
            await self.clock.sleep(gc.update_s)
            person = self.presence.speaker()
            if person is None:
                continue
            sid = person.id
            g = gaze_angles(np.asarray(person.position_m), eyes, gc.alpha)
            angles = np.array([g.gaze_yaw, g.gaze_pitch])
            ours = self.executor.current()["layers"].get("gaze") == GAZE_TRACK_NAME
            if sid == last_id and (not ours or np.abs(angles - last_angles).max() < gc.min_change_rad):
                continue
            values = gaze_channel_values(self.robot, g)
            traj = Trajectory(GAZE_TRACK_NAME, channels, np.array([[values[n] for n in GAZE_CHANNELS]]),
                              self.rate_hz, hold_end=True, approach_s=gc.approach_s,
                              params={"speaker": sid, "phi": g.gaze_yaw, "theta": g.gaze_pitch})
            try:
                self.executor.play(traj, "gaze")
            except GestureError:
                continue  # a hold (fault, operator stop): follow the speaker once it is lifted
            last_id, last_angles = sid, angles
