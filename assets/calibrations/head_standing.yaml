# Default egocentric camera placement: a person standing just behind the robot, looking at
# the work area over its base. Measured on the real EgoMAN-7B examples (retargeting-notes.md):
# 0.2 m behind and 1.0 m above the base, looking along base +x, pitched 40 degrees down.
# This puts the predicted hands in front of the robot and above its mounting plane.
# Without gravity in EgoMAN data, head pitch and height cannot be told apart: this is a
# choice, not a measurement. Give your own with --calib FILE (same keys).
name: head_standing
description: head-mounted camera of a person standing 0.2 m behind the robot base, 40 deg pitch
camera_frame: upright        # T_base_cam's camera axes: "upright" (OpenCV: x right, y down, z forward) or "raw" (Aria RGB sensor)
T_base_cam:
  position: [-0.20, 0.0, 1.00]
  look:                      # or give `rotation:` as a 3x3 matrix (columns = camera x, y, z in the base frame)
    yaw_deg: 0.0             # 0 = looking along base +x, positive turns left (towards +y)
    pitch_down_deg: 40.0
    roll_deg: 0.0
