"""The gaze layer follows the speaker, yields to neck gestures and takes the neck back."""

import asyncio

import numpy as np

from conftest import start_runtime, stop_runtime, write_config


def test_gaze_follows_the_speaker_yields_to_a_nod_and_turns_to_a_new_speaker(tmp_path):
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt, task = await start_runtime(cfg)
        yaw = rt.robot.index("neck_yaw")
        pitch = rt.robot.index("neck_pitch")
        await rt.person_at("amy", [0.9, 1.2, 1.2])      # to the robot's left
        await rt.person_at("bob", [-0.9, 1.2, 1.2])     # to its right
        await rt.hear("hello there", speaker="amy")
        await rt.clock.sleep(2.0)
        left_yaw = rt.executor.position[yaw]
        layers = rt.executor.current()["layers"]
        # a nod uses the neck: it overrides the gaze's pitch while it plays
        rt.executor.play(rt.library.synthesize("YES", {}), "gesture")
        pitches = []
        for _ in range(30):
            await rt.clock.sleep(1 / 30)
            pitches.append(rt.executor.position[pitch])
        await rt.clock.sleep(3.0)
        back = rt.executor.current()["layers"]
        yaw_after_nod = rt.executor.position[yaw]
        await rt.hear("and what about me", speaker="bob")
        await rt.clock.sleep(2.0)
        right_yaw = rt.executor.position[yaw]
        await stop_runtime(rt, task)
        return left_yaw, layers, pitches, back, yaw_after_nod, right_yaw

    left_yaw, layers, pitches, back, yaw_after_nod, right_yaw = asyncio.run(main())
    assert left_yaw > 0.4                       # turned toward amy, head carries most of it
    assert np.ptp(pitches) > 0.1                # the nod moved the neck
    assert back["gesture"] is None and back["gaze"] is not None
    assert abs(yaw_after_nod - left_yaw) < 0.05  # and the gaze has the neck back
    assert right_yaw < -0.4                     # a new speaker: the gaze turns to bob
