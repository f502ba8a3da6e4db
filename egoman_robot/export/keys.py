"""The exported datasets' feature keys: the one home of these names."""

STATE = "observation.state"  # measured joint positions, then the gripper states (0 open .. 1 closed)
ACTION = "action"  # absolute joint targets, then the gripper commands, of the next frame
IMAGE_PREFIX = "observation.images."  # + camera name: one video per camera
PROVENANCE = ("provenance.seed", "provenance.sample", "provenance.attempt")  # per frame, int64 (1,)
CONTACT_FORCE = "observation.contact_force"  # float32 (1,), N: the largest robot contact normal force over the frame's steps
# float32 (E,): the target object's pose, the task's progress variable and the grasp site, base frame;
# its names (sim.environment_state.ENVIRONMENT_STATE_NAMES) are in the feature's metadata
ENVIRONMENT_STATE = "observation.environment_state"
